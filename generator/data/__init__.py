"""Dataset converters and simulators behind ``snippet data``: one module per source, each with ``run(args)``."""
