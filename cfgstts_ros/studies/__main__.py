"""Command line: ``python -m cfgstts_ros.studies <name> [options]`` (``ros2 run
cfgstts_ros study <name>``). Names: modal, rated, sweep, backlash, shaft-stiffness,
mesh-stiffness, phase, calibrate, report. Every study writes a PNG, a CSV/JSON and
prints a short table; outputs go to studies_out/<name>/ unless --out is given."""
from __future__ import annotations

import argparse
import importlib
import sys

from cfgstts_ros.model import ModelError, load_params

from .common import StudyError

# name -> (module, one-line help)
STUDIES = {
    "modal": ("modal", "Table 4 vs the model's natural frequencies; Fig. 9 mode shapes"),
    "rated": ("rated", "rated condition at steady state (Figs. 10-14)"),
    "sweep": ("sweep", "RMS DTE against speed (Fig. 15)"),
    "backlash": ("backlash", "the five backlash cases and the 0-80 um series (Figs. 19-21)"),
    "shaft-stiffness": ("stiffness", "input-shaft torsional stiffness series (Fig. 22)"),
    "mesh-stiffness": ("stiffness", "mean mesh stiffness series (Fig. 23)"),
    "phase": ("phase", "odd vs even pinion tooth number (Fig. 24)"),
    "calibrate": ("calibrate", "fit unknown parameters to natural frequencies"),
    "report": ("report", "regenerate docs/REPRODUCTION.md and docs/figures/"),
}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m cfgstts_ros.studies",
                                 description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="study", metavar="<name>", required=True)
    for name, (mod, hlp) in STUDIES.items():
        sp = sub.add_parser(name, help=hlp, description=hlp)
        sp.add_argument("--params", metavar="YAML", default=None,
                        help="model configuration (default: the shipped config/model.yaml)")
        sp.add_argument("--variant", choices=("paper", "opposed"), default=None,
                        help="override geometry.variant")
        sp.add_argument("--out", metavar="DIR", default=None,
                        help=f"output folder (default studies_out/{name}/)")
        sp.add_argument("--workers", type=int, default=None,
                        help="processes for long studies (default: 2 or the core count)")
        sp.add_argument("--quiet", action="store_true", help="no progress bar")
        m = importlib.import_module(f"cfgstts_ros.studies.{mod}")
        if mod == "stiffness":
            m.add_arguments(sp, name)
        else:
            m.add_arguments(sp)
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    mod = importlib.import_module(f"cfgstts_ros.studies.{STUDIES[args.study][0]}")
    try:
        if args.workers is not None and args.workers < 1:
            raise StudyError(f"--workers: got {args.workers}, allowed: >= 1")
        p = load_params(args.params)
        if args.variant:
            p = p.replace({"geometry": {"variant": args.variant}})
        if mod.__name__.endswith("stiffness"):
            return mod.main(args, p, args.study)
        return mod.main(args, p)
    except (StudyError, ModelError) as e:
        print(f"study {args.study}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:            # e.g. `modal --json | head`: the reader left
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
