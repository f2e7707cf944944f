"""A result directory's record of its runs: summary.csv and manifest.json written from the runs'
records, with what the manifest says of an ensemble (the main command's and ``check --out``'s)."""

from __future__ import annotations

from gufic_bench.seam.backend import load_backend


def ensemble_record(specs: list, spread: str) -> dict | None:
    """What the manifest records of an ensemble: its members, its spread and what the members
    were drawn from (the micro-perturbation, and each scenario's tolerances with their
    sources); None when the runs are no ensemble."""
    members = {sp.member for sp in specs}
    if members == {None}:
        return None
    from gufic_bench.config import start

    rec = {"members": len(members), "spread": spread,
           "numerical": {"seed": start.ENSEMBLE_SEED, "position_std_m": start.POSITION_STD_M,
                         "rotation_std_rad": start.ROTATION_STD_RAD}}  # fmt: skip
    if spread == "tolerances":
        from gufic_bench.config.tolerances import TOLERANCE_SEED

        scenarios = {sp.scenario.name: sp.scenario.tolerances.as_record() for sp in specs}
        rec["tolerances"] = {"seed": TOLERANCE_SEED, "scenarios": scenarios}
    return rec


def write_directory(
    rd, specs: list, records: dict, argv: list[str], missing: list[str], spread: str = "numerical"
) -> dict[str, str]:
    """summary.csv and manifest.json of the runs in ``records`` into the work directory (an
    ensemble's members drawn over ``spread``); returns the engines' versions."""
    from gufic_bench.store.results import write_results

    versions: dict[str, str] = {}
    diagnostics: dict[str, dict] = {}
    for b in sorted({sp.backend for sp in specs}):
        cls = load_backend(b)
        versions |= cls.versions()
        diag = cls.diagnostics(specs[0].scenario.scene)
        if diag:
            diagnostics[b] = diag
    ordered = [records[sp.run_id] for sp in specs if sp.run_id in records]
    write_results(rd.work, ordered, versions, argv, diagnostics, missing, final=rd.final,
                  ensemble=ensemble_record(specs, spread))  # fmt: skip
    return versions
