import sys

from conesim.cli import main

sys.exit(main())
