"""`python -m panotrack ...` is the `panotrack` command."""
import sys

from panotrack.app.cli import main

sys.exit(main())
