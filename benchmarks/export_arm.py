"""Cost of the exported controllers on a Cortex-M4F: object size and instructions per step.

Run:  .venv/bin/python benchmarks/export_arm.py [--quick] [--json FILE] [--calls 5] [--mhz 168]
(``--quick``: the Bee++ cascade only, one call per sample; without the toolchain it says so and
stops with status 0, so that ``make bench`` runs where the ARM tools are not installed.)

Needs Debian's ``gcc-arm-none-eabi libnewlib-arm-none-eabi gcc-arm-linux-gnueabihf
libc6-dev-armhf-cross qemu-user``.  For each controller (BeeCascaded, SingleLoopAdaptive) on
each robot (Bee++, RoboBee), in double and in float (``--float``), the controller is exported
with ``--target cortex-m4f`` and its Makefile builds ``NAME.o`` (``arm-none-eabi-gcc
-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -O2``); ``arm-none-eabi-size`` gives
text / data / bss.  That object, linked with newlib's libm and the M4F libgcc (the routines a
firmware links: ``sinf``, ``__aeabi_dmul`` ...), runs under ``qemu-arm``, which counts the
instructions one ``NAME_step`` (and ``NAME_actuator_map``) executes (``-singlestep -d
exec,nochain``; the mean over three samples of a recorded paper flight: its start, middle and
end).  The baseline, measured in the same run, is the float export: the double figures are
given as a ratio to it.

The time is an ESTIMATE: instructions / clock (168 MHz, a typical STM32F4), i.e. one
instruction per cycle.  A Cortex-M4 averages more than one cycle per instruction (loads,
divisions and square roots of 14 cycles, flash wait states), so read it as a lower bound next
to the control period (Bee++ 2 kHz = 500 us, Bena et al. 2022; RoboBee 10 kHz = 100 us,
Chirarattananon et al. 2014), and time the step on the board before flying.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import plant  # noqa: E402
from controllers import export_c  # noqa: E402
from controllers.export import _arm  # noqa: E402
from experiments.papers.chirarattananon import min_snap_trajectory  # noqa: E402
from experiments.registry import make_controller, make_robot  # noqa: E402
from trajgen import references as R  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _harness import Record, parser  # noqa: E402

CASES = [("bee++", "cascaded"), ("bee++", "adaptive"), ("robobee", "cascaded"),
         ("robobee", "adaptive")]


def _samples(robot, ctrl):
    """Three (xc, y, r, u) samples of a 1-s paper flight: start, middle, end."""
    ref = R.infinity() if isinstance(robot, plant.BeePlusPlus) else min_snap_trajectory(1.5)
    log = plant.simulate(robot, ctrl, ref, 1.0, seed=1, compile=False)
    k = np.array([1, len(log.t) // 2, len(log.t) - 1])
    xc = log.controller_state[k - 1].reshape(len(k), ctrl.n_state)
    return xc, log.measurement[k], log.reference[k], log.command[k]


def _size(directory: Path, name: str) -> tuple[int, int, int]:
    done = subprocess.run(["make", "-C", str(directory)], capture_output=True, text=True,
                          check=True)
    m = re.search(r"^\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+\w+\s+\S*" + name + r"\.o$", done.stdout,
                  re.M)
    return tuple(int(v) for v in m.groups())


def main() -> None:
    """Print the size and instruction table."""
    ap = parser(__doc__)
    ap.add_argument("--calls", type=int, default=None,
                    help="calls counted per sample (5; --quick: 1)")
    ap.add_argument("--mhz", type=float, default=168.0, help="clock of the estimate (MHz)")
    args = ap.parse_args()
    args.calls = args.calls or (1 if args.quick else 5)
    record = Record("export_arm", args)
    missing = _arm.missing_tools(_arm.CROSS_CC, _arm.EMULATOR, _arm.M_CC, "arm-none-eabi-size")
    if missing:
        message = f"needs {', '.join(missing)}: {_arm.APT_LINE}"
        if args.quick:
            print(f"export_arm skipped: {message}")
            return
        sys.exit(message)
    print(f"Cortex-M4F (arm-none-eabi-gcc -O2), instructions counted under qemu-arm; time = "
          f"instructions / {args.mhz:g} MHz, an ESTIMATE (1 instruction per cycle: a lower "
          "bound)\n")
    print("| robot | controller | precision | text / data / bss (B) | NAME_step instructions "
          "| est. time at clock | period | share | NAME_actuator_map instructions |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory(prefix="mf-bench-arm-") as tmp:
        for robot_name, ctrl_name in CASES[:1] if args.quick else CASES:
            robot = make_robot(robot_name)
            ctrl = make_controller(ctrl_name, robot)
            xc, y, r, u = _samples(robot, ctrl)
            period = 1e6 / ctrl.rate
            base = None
            for precision in ("float", "double"):
                d = Path(tmp) / f"{robot_name}-{ctrl_name}-{precision}".replace("+", "p")
                ex = export_c(ctrl, d / "pkg", name="mf", precision=precision,
                              target="cortex-m4f")
                text, data, bss = _size(ex.directory, "mf")
                prog = _arm.build_emulated(ex, d / "build", core="cortex-m4f",
                                           m4f_object=ex.directory / "mf.o")
                steps = np.mean([_arm.instructions_per_call(prog, ex, xc[i], y[i], r[i],
                                                            calls=args.calls)
                                 for i in range(len(y))])
                amap = "–"
                if ex.has_actuator_map:
                    amap = f"{np.mean([_arm.instructions_per_call(prog, ex, xc[i], y[i], r[i], u=u[i], calls=args.calls) for i in range(len(y))]):.0f}"  # noqa: E501
                base = steps if base is None else base
                us = steps / args.mhz
                ratio = "" if precision == "float" else f" ({steps / base:.1f}x float)"
                print(f"| {robot.name} | {type(ctrl).__name__} | {precision} | {text} / {data} "
                      f"/ {bss} | {steps:.0f}{ratio} | {us:.1f} us | {period:.0f} us | "
                      f"{100 * us / period:.1f} % | {amap} |", flush=True)
                key = f"{robot.name}_{type(ctrl).__name__}"
                record.figure(f"{key}_{precision}_step_instructions", steps, "instructions",
                              baseline=None if precision == "float"
                              else f"{key}_float_step_instructions")
                record.figure(f"{key}_{precision}_text_bytes", text, "bytes")
    record.write()


if __name__ == "__main__":
    main()
