import sys

from egodist.cli.main import main

sys.exit(main())
