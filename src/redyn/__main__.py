import sys

from redyn.cli.app import main

sys.exit(main())
