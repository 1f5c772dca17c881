import sys

from acef.cli.main import main

sys.exit(main())
