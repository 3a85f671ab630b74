import sys

from slapsig.cli import main

sys.exit(main())
