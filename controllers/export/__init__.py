"""C export of any controller: the CasADi step as self-contained C99, checked in the loop.

:func:`export_c` writes ``NAME.c``/``NAME.h`` with ``NAME_step``, ``NAME_initial_state`` and, for
robots with a drive-level map (the Bee++), ``NAME_actuator_map``; ``NAME.json`` with the layouts;
an example program and its Makefile.  :func:`load_external` compiles the exported file into a
CasADi external (the C code itself, not a re-generation) and :func:`fly_exported` flies it in the
simulator's closed loop.  ``precision="float"`` is single precision throughout (float math
functions and constants, no promotion to double); ``target="cortex-m4f"`` writes a Makefile for
``arm-none-eabi-gcc``, and ``controllers.export._arm`` runs an export on an emulated ARM core.
"""

from controllers.export._in_loop import fly_exported, load_external
from controllers.export._layout import signal_layout
from controllers.export._package import ExportedController, export_c

__all__ = ["ExportedController", "export_c", "fly_exported", "load_external", "signal_layout"]
