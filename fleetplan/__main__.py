import sys

from fleetplan.cli import main

sys.exit(main())
