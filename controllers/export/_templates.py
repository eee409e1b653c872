"""C text of the exported package: wrapper, header, example program and Makefile."""

from __future__ import annotations

_BANNER = """/* {name}: {what}, exported by microflight (controllers.export_c).
 * C99, only <math.h> and <string.h>; no allocation, no mutable globals.  Generated: edit the
 * controller in Python and export again instead of editing this file. */
"""


def source(f: dict, generated: str, step_call: str, init_call: str, map_call: str) -> str:
    """``NAME.c``: the static generated code followed by the entry points."""
    name, real, n = f["name"], f["real"], f["n"]
    parts = [_BANNER.format(name=name, what="controller step"), f'#include "{name}.h"',
             generated]
    if n:
        step = f"""int {name}_step(const {real} *xc, const {real} *y, const {real} *r,
    {real} *xc_next, {real} *u)
{{
  {real} xc_in[{n}];
  int rc, i;
  if (!xc || !y || !r || !xc_next || !u) return -1;
  memcpy(xc_in, xc, sizeof xc_in); /* xc_next may be xc */
{step_call}
  if (rc) return 1;
  for (i = 0; i < {n}; ++i) if (!isfinite(xc_next[i])) return 1;
  for (i = 0; i < {f["cmd"]}; ++i) if (!isfinite(u[i])) return 1;
  return 0;
}}
"""
        init = f"""void {name}_initial_state(const {real} *y0, const {real} *r0, {real} *xc0)
{{
  int rc;
  if (!y0 || !r0 || !xc0) return;
{init_call}
  (void)rc;
}}
"""
    else:
        step = f"""int {name}_step(const {real} *xc, const {real} *y, const {real} *r,
    {real} *xc_next, {real} *u)
{{
  int rc, i;
  (void)xc; (void)xc_next;
  if (!y || !r || !u) return -1;
{step_call}
  if (rc) return 1;
  for (i = 0; i < {f["cmd"]}; ++i) if (!isfinite(u[i])) return 1;
  return 0;
}}
"""
        init = f"""void {name}_initial_state(const {real} *y0, const {real} *r0, {real} *xc0)
{{
  (void)y0; (void)r0; (void)xc0;
}}
"""
    parts += [step, init]
    if f["has_map"]:
        parts.append(f"""void {name}_actuator_map(const {real} *u, {real} *wing)
{{
  int rc;
  if (!u || !wing) return;
{map_call}
  (void)rc;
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
void {name}_actuator_map(const {real} *u, {real} *wing);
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
 * Returns 0 on success, 1 when an output is not finite (a non-finite input), -1 for a NULL
 * pointer.  xc_next may point to xc. */
int {name}_step(const {real} *xc, const {real} *y, const {real} *r, {real} *xc_next,
    {real} *u);

/* Controller state at t = 0 from the first measurement y0 and reference sample r0. */
void {name}_initial_state(const {real} *y0, const {real} *r0, {real} *xc0);
{extra}
#ifdef __cplusplus
}}
#endif

#endif /* {guard} */
"""


def example(f: dict, idx: dict) -> str:
    """``example_main.c``: one step on a hover measurement, the command printed."""
    name, real = f["name"], f["real"]
    fmt = "%.17g" if real == "double" else "%.9g"
    n = max(f["n"], 1)
    wing = ""
    if f["has_map"]:
        wing = f"""  {{
    {real} wing[{name}_WING_DIM];
    {name}_actuator_map(u, wing);
    for (i = 0; i < {name}_WING_DIM; ++i) printf("wing[%d] = {fmt}\\n", i, (double)wing[i]);
  }}
"""
    return f"""/* One step of {name} at hover (at rest at the origin, level, reference = the same
 * point): prints the command u = [f (N), tau_1, tau_2, tau_3 (N m)]. */
#include <stdio.h>
#include "{name}.h"

int main(void)
{{
  {real} y[{name}_MEAS_DIM] = {{0}}, r[{name}_REF_DIM] = {{0}}, u[{name}_CMD_DIM];
  {real} xc[{n}] = {{0}};
  int i, rc;
  y[{idx["q_w"]}] = 1; /* unit quaternion [1, 0, 0, 0] */
  {name}_initial_state(y, r, xc);
  rc = {name}_step(xc, y, r, xc, u);
  printf("{name}_step returned %d\\n", rc);
  for (i = 0; i < {name}_CMD_DIM; ++i) printf("u[%d] = {fmt}\\n", i, (double)u[i]);
{wing}  return rc == 0 ? 0 : 1;
}}
"""


def makefile(f: dict) -> str:
    """``Makefile``: ``make`` builds the example and runs it."""
    name = f["name"]
    return f"""# Builds and runs the example for {name} (exported by microflight).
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
