"""``uav-fdi alfa DIR [--json] [--out DIR] [--model FILE]``: evaluate every ALFA flight under DIR.

The flights are read without their logged outputs (``mavros-rc-out`` and
``mavros-vfr_hud`` are neither needed nor opened); the models and thresholds
come from ``aircraft/carbonz-t28/model.json`` (or ``--model``).

Example
-------
>>> from uav_fdi.cli import main
>>> main(["alfa", "/nonexistent"])
2
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from uav_fdi.errors import UserInputError

__all__ = ["register", "run"]


def run(folder, *, model=None, out=None, figures=True, glr=False):
    """Evaluate the flights under ``folder``; returns ``(results, payload)``.

    Parameters
    ----------
    folder : str or os.PathLike
        A folder of ALFA sequences (processed per-topic CSV layout), or one
        sequence's folder.
    model : str or os.PathLike or None, optional
        The identified model file; None (default):
        ``aircraft/carbonz-t28/model.json``.
    out : str or os.PathLike or None, optional
        A folder to write ``alfa.json`` (and the figures) into; its parent
        must exist.  None (default): nothing is written.
    figures : bool, optional
        With ``out``, also write one PNG figure per flight (default True).
    glr : bool, optional
        Also alarm on the per-hypothesis likelihood ratios (default False).

    Returns
    -------
    tuple
        ``(results, payload)``: the per-flight evaluations and the JSON
        object ``{"flights": [...], "summary": {...}}``.
    """
    from uav_fdi.alfa.evaluate import evaluate_flight, summarize
    from uav_fdi.alfa.model import detector_from_file, plant_from_file
    from uav_fdi.alfa.observer_check import run_uidfo, uidfo_check
    from uav_fdi.alfa.reader import find_flights, read_flight

    if out is not None:  # the output folder's names and parent, before anything is read or designed
        from uav_fdi.validation import output_path

        output_path(out, "--out", folder=True, create=False)
    flights = find_flights(folder)
    det = detector_from_file(model, glr=glr)
    plant = plant_from_file(model)
    check = uidfo_check(plant.A, plant.B)
    out_dir = None
    if out is not None:
        out_dir = Path(out)
        if out_dir.exists() and not out_dir.is_dir():
            raise UserInputError(f"--out: {out_dir} exists and is not a folder; choose another path")
        if not out_dir.parent.is_dir():
            raise UserInputError(f"--out: parent folder {out_dir.parent} does not exist; create it first")
    records = [read_flight(f, outputs=False) for f in flights]  # all read (and validated) before writing
    results = []
    for rec in records:
        res = evaluate_flight(rec, det, keep_series=out_dir is not None)
        if out_dir is not None and check.get("designed"):
            res.series["uidfo"] = run_uidfo(check["_design"], res.series["x"], res.series["u_hat"][:, 0],
                                            rec.rate_hz)
        results.append(res)
    summary = summarize(results)
    summary["settings"]["glr_alarms"] = bool(glr)
    payload = {"flights": [r.to_json() for r in results], "summary": summary}
    if out_dir is not None:
        from uav_fdi.alfa.figures import flight_figure

        out_dir.mkdir(exist_ok=True)
        if figures:
            for r in results:
                flight_figure(r, out_dir / f"{r.flight}.png")
        (out_dir / "alfa.json").write_text(json.dumps(payload, indent=1) + "\n")
    return results, payload


def _cmd(args) -> int:
    results, payload = run(args.dir, model=args.model, out=args.out, glr=args.glr)
    if args.json:
        sys.stdout.write(json.dumps(payload) + "\n")
        return 0
    w = sys.stdout.write
    for r in payload["flights"]:
        det = f"detected +{r['detection_delay_s']:.2f} s, isolated {r['isolated']}" if r["detected"] else (
            "not detected" if r["failure"] else "no failure")
        w(f"{r['flight']:<62} {str(r['failure']):<32} {det}; false alarms {r['false_alarms']}\n")
    w("\nper failure type\n")
    for g, b in payload["summary"]["per_type"].items():
        w(f"  {g:<28} flights {b['flights']:>2}  detected {b['detected']:>2}  delay mean {b['delay_mean_s']} s "
          f"max {b['delay_max_s']} s  isolation {b['isolation_accuracy']}  false alarms {b['false_alarms']}\n")
    if args.out:
        w(f"\nwrote {args.out}/alfa.json and one figure per flight\n")
    return 0


def register(sub) -> None:
    """Add the ``alfa`` sub-command to the ``uav-fdi`` parser's sub-parsers ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers object of the ``uav-fdi`` parser
        (``parser.add_subparsers()``), to which the sub-command is added.
    """
    p = sub.add_parser("alfa", help="detect and isolate the real actuator failures of ALFA flights",
                       description="Evaluate every ALFA sequence (processed per-topic CSV layout) under DIR with the "
                                   "identified Carbon-Z T-28 models. The flights' logged outputs (rc-out, vfr_hud) "
                                   "are not read.")
    p.add_argument("dir", help="folder of ALFA sequences (or one sequence folder)")
    p.add_argument("--json", action="store_true", help='print one JSON object {"flights": [...], "summary": {...}}')
    p.add_argument("--out", help="also write alfa.json and one PNG figure per flight to this folder")
    p.add_argument("--glr", action="store_true",
                   help="also alarm on the per-hypothesis likelihood ratios (more detections, and false alarms in "
                        "fault-free flights under leave-one-out: docs/alfa.md)")
    p.add_argument("--model", help="identified model file (default aircraft/carbonz-t28/model.json)")
    p.set_defaults(func=_cmd)
