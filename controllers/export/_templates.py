"""C text of the exported package: wrapper, header, example program and Makefile."""

from __future__ import annotations

#: A line in every file the export writes: what tells a file of a previous export (replaced
#: silently) from a file of the user's (never replaced without ``force``).
MARKER = "microflight-export: generated file; the next export into this folder replaces it."

_BANNER = """/* {name}: {what}, exported by microflight (controllers.export_c).
 * C99, only <math.h> and <string.h>; no allocation, no mutable globals.  Generated: edit the
 * controller in Python and export again instead of editing this file.
 * """ + MARKER + """ */
"""

_STATUS = "0 on success, 1 when an input or an output is not finite, -1 for a NULL pointer"


def source(f: dict, generated: str, step_call: str, init_call: str, map_call: str) -> str:
    """``NAME.c``: the static generated code followed by the entry points.

    Every entry point returns ``int``: 0, 1 when an input or an output is not finite (the
    outputs are written but must not be used), -1 for a NULL pointer.
    """
    name, real, n = f["name"], f["real"], f["n"]
    fin = f"{name}_all_finite_"
    helper = f"""static int {fin}(const {real} *v, int len)
{{
  int i;
  for (i = 0; i < len; ++i) if (!isfinite(v[i])) return 0;
  return 1;
}}
"""
    parts = [_BANNER.format(name=name, what="controller step"), f'#include "{name}.h"',
             generated, helper]
    if n:
        step = f"""int {name}_step(const {real} *xc, const {real} *y, const {real} *r,
    {real} *xc_next, {real} *u)
{{
  {real} xc_in[{n}];
  int rc;
  if (!xc || !y || !r || !xc_next || !u) return -1;
  memcpy(xc_in, xc, sizeof xc_in); /* xc_next may be xc */
{step_call}
  if (rc || !{fin}(xc_in, {n}) || !{fin}(y, {f["meas"]}) || !{fin}(r, {f["ref"]})) return 1;
  return {fin}(xc_next, {n}) && {fin}(u, {f["cmd"]}) ? 0 : 1;
}}
"""
        init = f"""int {name}_initial_state(const {real} *y0, const {real} *r0, {real} *xc0)
{{
  int rc;
  if (!y0 || !r0 || !xc0) return -1;
{init_call}
  if (rc || !{fin}(y0, {f["meas"]}) || !{fin}(r0, {f["ref"]})) return 1;
  return {fin}(xc0, {n}) ? 0 : 1;
}}
"""
    else:
        step = f"""int {name}_step(const {real} *xc, const {real} *y, const {real} *r,
    {real} *xc_next, {real} *u)
{{
  int rc;
  (void)xc; (void)xc_next;
  if (!y || !r || !u) return -1;
{step_call}
  if (rc || !{fin}(y, {f["meas"]}) || !{fin}(r, {f["ref"]})) return 1;
  return {fin}(u, {f["cmd"]}) ? 0 : 1;
}}
"""
        init = f"""int {name}_initial_state(const {real} *y0, const {real} *r0, {real} *xc0)
{{
  (void)xc0;
  if (!y0 || !r0) return -1;
  return {fin}(y0, {f["meas"]}) && {fin}(r0, {f["ref"]}) ? 0 : 1;
}}
"""
    parts += [step, init]
    if f["has_map"]:
        parts.append(f"""int {name}_actuator_map(const {real} *u, {real} *wing)
{{
  int rc;
  if (!u || !wing) return -1;
{map_call}
  if (rc || !{fin}(u, {f["cmd"]})) return 1;
  return {fin}(wing, 4) ? 0 : 1;
}}
""")
    return "\n".join(parts)


def header(f: dict, layout: str) -> str:
    """``NAME.h``: the macros and the prototypes."""
    name, real = f["name"], f["real"]
    guard = f"{name.upper()}_H_INCLUDED"
    lay = "\n".join(f" *   {line}" for line in layout.splitlines())
    extra = ""
    if f["has_map"]:
        extra = f"""
/* Wing drive levels gamma_1..4 in [0, 1] for command u (Bena et al. 2022, eqs. (9)-(11)) with the
 * prioritized saturation of plant.bee.prioritized_allocation: thrust, then roll/pitch, then yaw. */
#define {name}_WING_DIM 4
/* Returns {_STATUS}. */
int {name}_actuator_map(const {real} *u, {real} *wing);
"""
    return f"""{_BANNER.format(name=name, what="controller step (header)")}
#ifndef {guard}
#define {guard}

#ifdef __cplusplus
extern "C" {{
#endif

/* Controller state entries (may be 0: then xc may be NULL). */
#define {name}_N_STATE {f["n"]}
/* Rate at which {name}_step must be called (Hz). */
#define {name}_RATE_HZ {f["rate"]!r}
#define {name}_MEAS_DIM {f["meas"]}
#define {name}_REF_DIM {f["ref"]}
#define {name}_CMD_DIM {f["cmd"]}

/* Layouts (plant.signals; index name [unit]); {name}.json lists the same.
{lay}
 */

/* One controller step: (xc, y, r) -> (xc_next, u), u = [f, tau_1, tau_2, tau_3].
 * Returns {_STATUS}
 * (the outputs are then written but must not be used).  xc_next may point to xc. */
int {name}_step(const {real} *xc, const {real} *y, const {real} *r, {real} *xc_next,
    {real} *u);

/* Controller state at t = 0 from the first measurement y0 and reference sample r0.
 * Returns {_STATUS}. */
int {name}_initial_state(const {real} *y0, const {real} *r0, {real} *xc0);
{extra}
#ifdef __cplusplus
}}
#endif

#endif /* {guard} */
"""


def example(f: dict, idx: dict) -> str:
    """``example_main.c``: one step on a hover measurement, the command printed (host)."""
    name, real = f["name"], f["real"]
    fmt = "%.17g" if real == "double" else "%.9g"
    n = max(f["n"], 1)
    wing = ""
    if f["has_map"]:
        wing = f"""  if (rc == 0) {{
    {real} wing[{name}_WING_DIM];
    rc = {name}_actuator_map(u, wing);
    printf("{name}_actuator_map returned %d\\n", rc);
    for (i = 0; i < {name}_WING_DIM; ++i) printf("wing[%d] = {fmt}\\n", i, (double)wing[i]);
  }}
"""
    return f"""/* One step of {name} at hover (at rest at the origin, level, reference = the same
 * point): prints the command u = [f (N), tau_1, tau_2, tau_3 (N m)].  A host program (printf).
 * {MARKER} */
#include <stdio.h>
#include "{name}.h"

int main(void)
{{
  {real} y[{name}_MEAS_DIM] = {{0}}, r[{name}_REF_DIM] = {{0}}, u[{name}_CMD_DIM];
  {real} xc[{n}] = {{0}};
  int i, rc;
  y[{idx["q_w"]}] = 1; /* unit quaternion [1, 0, 0, 0] */
  rc = {name}_initial_state(y, r, xc);
  printf("{name}_initial_state returned %d\\n", rc);
  if (rc != 0) return 1;
  rc = {name}_step(xc, y, r, xc, u);
  printf("{name}_step returned %d\\n", rc);
  for (i = 0; i < {name}_CMD_DIM; ++i) printf("u[%d] = {fmt}\\n", i, (double)u[i]);
{wing}  return rc == 0 ? 0 : 1;
}}
"""


#: Compiler flags of a Cortex-M4F (single-precision FPU, hard-float calling convention).
CORTEX_M4F_FLAGS = "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard"
#: Debian/Ubuntu packages of its toolchain.
CORTEX_M4F_APT = "gcc-arm-none-eabi libnewlib-arm-none-eabi"


def makefile(f: dict, target: str = "host") -> str:
    """``Makefile``: for ``host``, ``make`` builds the example and runs it; for
    ``cortex-m4f``, ``make`` cross-compiles ``NAME.o`` / ``libNAME.a`` with
    ``arm-none-eabi-gcc`` and prints their size, ``make run-host`` runs the example here."""
    name = f["name"]
    if target == "cortex-m4f":
        note = ""
        if f["real"] == "double":
            note = ("# NOTE: a double export; the M4F's FPU is single precision, so every double "
                    "operation\n# runs as a software routine.  Export with --float for the "
                    "FPU.\n")
        return f"""# {name} for a Cortex-M4F with arm-none-eabi-gcc (exported by microflight).
# {MARKER}
# Toolchain (Debian/Ubuntu): apt-get install {CORTEX_M4F_APT}
# `make` builds {name}.o and lib{name}.a for the target and prints their size (link them into the
# flight firmware); `make run-host` builds example_main.c with the host compiler and runs it.
# Adding -fno-math-errno to CFLAGS lets gcc inline sqrtf as one vsqrt.f32.
{note}CROSS ?= arm-none-eabi-
CC = $(CROSS)gcc
AR = $(CROSS)ar
SIZE = $(CROSS)size
ARCH = {CORTEX_M4F_FLAGS}
CFLAGS ?= -std=c99 -Wall -Wextra -pedantic -O2
HOST_CC ?= cc
HOST_CFLAGS ?= -std=c99 -Wall -Wextra -pedantic -O2

.PHONY: all run-host clean
all: lib{name}.a
\t$(SIZE) {name}.o

{name}.o: {name}.c {name}.h
\t$(CC) $(ARCH) $(CFLAGS) -c {name}.c -o $@

lib{name}.a: {name}.o
\t$(AR) rcs $@ {name}.o

run-host: example_host
\t./example_host

example_host: example_main.c {name}.c {name}.h
\t$(HOST_CC) $(HOST_CFLAGS) -o $@ example_main.c {name}.c -lm

clean:
\trm -f {name}.o lib{name}.a example_host
"""
    return f"""# Builds and runs the example for {name} (exported by microflight).
# {MARKER}
CC ?= cc
CFLAGS ?= -std=c99 -Wall -Wextra -pedantic -O2
LDLIBS = -lm

.PHONY: run clean
run: example_main
\t./example_main

example_main: example_main.o {name}.o
\t$(CC) $(CFLAGS) -o $@ example_main.o {name}.o $(LDLIBS)

example_main.o: example_main.c {name}.h
\t$(CC) $(CFLAGS) -c example_main.c

{name}.o: {name}.c {name}.h
\t$(CC) $(CFLAGS) -c {name}.c

clean:
\trm -f example_main example_main.o {name}.o
"""
