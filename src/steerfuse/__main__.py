import sys

from steerfuse.cli import main

sys.exit(main())
