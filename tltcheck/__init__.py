"""tltcheck: a verification testbed for control synthesis with Temporal Logic Trees.

The modules read as the pipeline reads:

``system``      finite controlled transition systems (DESIGN §1)
``operators``   exact Pre, R, RCI, Live (DESIGN §4)
``logic``       the LTL front end on Spot (DESIGN §2)
``tree``        the Temporal Logic Tree (DESIGN §4)
``controller``  the online TLT controller and task progression (DESIGN §5)
``game``        the automaton baseline: parity game with Spot (DESIGN §3)
``checker``     exact closed-loop checking and witnesses (DESIGN §6)
``abstraction`` sound finite abstraction of continuous dynamics (DESIGN §7)
"""

from .errors import TltcheckError
from .system import CTS, load_system

__version__ = "0.1.0"
__all__ = ["CTS", "load_system", "TltcheckError", "__version__"]
