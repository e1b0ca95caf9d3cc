"""The application: the command line and its command adapters, the end-to-end run, scene files, animation,
the interactive session and play server (:mod:`app.interactive`) and every export (:mod:`app.export`).

It may import every other package of the project; nothing imports it.
"""
