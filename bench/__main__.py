"""`python -m frobot.bench echo ENDPOINT`: the echo peer of the raw Zenoh round trip."""
import sys

from frobot.bench.figures import _echo, run_all

if len(sys.argv) == 3 and sys.argv[1] == "echo":
    _echo(sys.argv[2])
else:
    run_all()
