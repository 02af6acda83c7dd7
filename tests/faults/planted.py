"""Planted faults: properties that crash, hang, blow memory, block the timer or kill their worker on chosen cases.

Loaded as a plug-in (``tltcheck.plugins.load``, or ``--plugin``), so that the
case processes (forked from the clean fork server, not from the test) load
it too. Which case misbehaves is read from the system's name
(``<campaign>-<index>``).
"""

import faulthandler
import os
import signal
import time

from tltcheck.harness.properties import HOLDS, PropertyResult, register_property

KINDS = ("crash", "sleep", "memory", "raise", "block", "killworker")
NAMES = [f"t_{k}" for k in KINDS]


def _bad(kind):
    def check(ctx, until=None, selection=None):
        i = int(ctx.system.name.rsplit("-", 1)[1])
        if i == 1 and kind == "crash":
            faulthandler.disable()  # a planted crash: keep the fault dump out of the log
            os.kill(os.getpid(), signal.SIGSEGV)
        if i == 2 and kind == "sleep":
            time.sleep(30)
        if i == 3 and kind == "memory":
            bytearray(8 * 2**30)
        if i == 4 and kind == "raise":
            raise RuntimeError("planted bug")
        if i == 5 and kind == "block":
            # the timer cannot fire: only the parent's hard deadline ends this
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
            time.sleep(60)
        if i == 6 and kind == "killworker":
            # the worker that forked this case dies (and the case with it): the run must go on
            os.kill(os.getppid(), signal.SIGKILL)
            time.sleep(60)
        return PropertyResult(f"t_{kind}", HOLDS)
    return check


for _k in KINDS:
    register_property(f"t_{_k}", per_controller=False)(_bad(_k))
