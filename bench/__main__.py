"""`python -m frobot.bench`: every figure (as `frobot bench`); `python -m frobot.bench sweep
[POINTS [DURATION]]`: only the sweep engines' (--jobs against --cluster local:N, 1 and 2 workers);
`python -m frobot.bench echo ENDPOINT`: the echo peer of the raw Zenoh round trip."""

import sys

from frobot.bench.exchange_host import add_exchange_host
from frobot.bench.figures import _echo, print_sweep_engines, run_all, sweep_engines

if len(sys.argv) == 3 and sys.argv[1] == "echo":
    _echo(sys.argv[2])
elif len(sys.argv) >= 2 and sys.argv[1] == "sweep":
    args = [float(a) for a in sys.argv[2:4]]
    print_sweep_engines(sweep_engines(int(args[0]) if args else 8, *args[1:]))
else:
    add_exchange_host(run_all())
