"""``python -m sea_diagnostics``: the ``sea-diagnostics`` command line."""
import sys

from .app.cli import main

sys.exit(main())
