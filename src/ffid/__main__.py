import sys

from ffid.cli import main

sys.exit(main())
