"""`python -m firmware build [-o PATH] [--board FILE] [--force]` (see firmware/build.py)."""
import sys

from firmware.build import main

try:
    sys.exit(main())
except KeyboardInterrupt:                 # build writes whole files and renames: nothing half-done
    print("interrupted", file=sys.stderr)
    sys.exit(130)
