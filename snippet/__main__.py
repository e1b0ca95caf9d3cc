import sys

from snippet.cli import main

sys.exit(main())
