"""``microflight reproduce``: every flight experiment of both papers, ours next to the paper's."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from experiments.cli import UserError, add_cluster_options, check_output
from experiments.cli.flight_options import add_flight_options, flight_conditions

HELP = ("fly every experiment of Bena et al. 2022 and Chirarattananon et al. 2014 and print "
        "our numbers next to the papers'")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``microflight reproduce``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    from experiments.papers.scenarios import SCENARIOS

    p.add_argument("--json", action="store_true",
                   help='print a JSON list of rows {"scenario", "robot", "controller", "metric", '
                        '"unit", "ours", "paper", "calibrated"} instead of the table')
    add_flight_options(
        p, workers="worker processes sharing the scenarios (default: all local cores)",
        quick="shortened flights (a smoke test; numbers not comparable to the papers)")
    add_cluster_options(p)
    p.add_argument("--only", nargs="+", metavar="SCENARIO", default=None,
                   help="run only these scenarios: " + ", ".join(SCENARIOS))
    p.add_argument("--figures", type=Path, default=None, metavar="DIR",
                   help="also draw the papers' figures from the flights into DIR")
    p.add_argument("--hypotheses", nargs="*", metavar="CANDIDATE", default=None,
                   help="instead of the scenario table, fly the candidate causes of the Bee++ "
                        "results we do not reproduce (tether, trim offsets, saturation, airflow; "
                        "all, or these) through the paper's scenarios and print what each "
                        "explains (experiments.papers.hypotheses)")


def run(args: argparse.Namespace) -> int:
    """Run the scenarios and print the rows.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.
    """
    from experiments.papers.scenarios import SCENARIOS, reproduce_rows, run_scenarios
    from experiments.results import format_rows, prediction_summary

    if args.hypotheses is not None:
        return _run_hypotheses(args)
    names = args.only or list(SCENARIOS)
    unknown = [n for n in names if n not in SCENARIOS]
    if unknown:
        raise UserError(f"--only: unknown scenario {unknown[0]!r}; choose from "
                        f"{', '.join(SCENARIOS)}")
    check_output(args.figures, "--figures", folder=True)
    start = time.perf_counter()

    conditions = flight_conditions(args)
    results = run_scenarios(names, conditions=conditions, quick=args.quick,
                            workers=args.workers, scheduler=args.scheduler)
    rows = reproduce_rows(results)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(format_rows(rows))
        for r in results:
            if r.scenario == "robobee_claim":
                from experiments.papers.claim import claim_table

                print("\n" + claim_table(r))
        within, n = prediction_summary(rows)
        print(f"\n{within} of {n} predictions (rows with a paper value, not calibrated) within "
              "± 30 % of the paper's value")
        print(f"{len(results)} scenarios, {conditions.describe()}, "
              f"{time.perf_counter() - start:.1f} s")
    if args.figures is not None:
        from experiments.figures import save, scenario_figures

        for r in results:
            for stem, fig in scenario_figures(r).items():
                save(fig, args.figures / f"{stem}.png")
        print(f"figures written to {args.figures}/", file=sys.stderr)
    return 0


def _run_hypotheses(args: argparse.Namespace) -> int:
    """``--hypotheses``: fly the candidates and print their table (or JSON rows)."""
    from experiments.papers import hypotheses as H

    if args.only or args.figures is not None:
        raise UserError("--hypotheses: flies the candidates only; leave out --only and --figures")
    conditions = flight_conditions(args)
    result = H.hypotheses(quick=args.quick, conditions=conditions, names=args.hypotheses or None,
                          workers=args.workers, scheduler=args.scheduler)
    if args.json:
        print(json.dumps(H.hypotheses_rows(result), indent=1))
    else:
        print(H.hypotheses_table(result))
        print(f"{len(result['results'])} candidates, {conditions.describe()}, "
              f"{result['wall_time']:.1f} s")
    return 0
