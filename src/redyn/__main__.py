import sys

from redyn.cli.main import main

sys.exit(main())
