"""`python -m ssao` runs the command line."""
import sys

from ssao.cli.main import main

sys.exit(main())
