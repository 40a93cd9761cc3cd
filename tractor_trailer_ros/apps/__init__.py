"""
The applications: ``simulate``, ``demo`` and ``analyze``.

``simulate`` runs the pure core, ``demo`` the nodes in one process in sim time, ``analyze`` reads
a bag. Each has ``build_parser()`` and ``main(argv=None) -> int``; a user's
mistake is one line on stderr and exit code 1, never a traceback.
"""
