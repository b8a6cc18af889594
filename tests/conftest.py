"""Settings for the whole test run."""

import signal

# A test run started in the background by a non-interactive shell (`pytest ... &` in a script)
# has SIGINT ignored, and Python then keeps it ignored, as do the `cbpp` processes the tests start
# (the Unix convention for background jobs; Python installs its KeyboardInterrupt handler only
# when the parent left SIGINT alone). The interrupt tests need Ctrl-C to be Python's, here and in
# those processes (a handled signal is reset to its default in a child).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
