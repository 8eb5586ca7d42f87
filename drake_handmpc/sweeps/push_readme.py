"""Across push sweeps: a sweep's short label and command line, and the README's table of
sweeps, in which a hand-only sweep (``--baselines none``) takes the no-hand cases of the
default sweep on its cells.

``docs/push_results.py`` prints the table from the committed ``results.json`` files;
``push-sweep`` labels its own figure with :func:`settings_label`.
"""

from __future__ import annotations

from collections.abc import Sequence

from drake_handmpc.sweeps.push_protocol import MONOTONIC_GRID_POINTS
from drake_handmpc.sweeps.push_tables import per_distance_rows, set_cell_gains


def stage1_label(stage1_text: str, hand_polygon: str | None = None,
                 overrides_text: str = "{}") -> str:
    """A short name of a sweep's ``--stage1`` YAML, ``--hand-polygon`` and ``--set``
    YAML: ``default``, ``DCM trigger``, ``paper's Stage 1``
    (``mpc.terminal: none``), ``hand on the real foot`` (``--hand-polygon real``), with
    any other field named in brackets."""
    import yaml

    data = yaml.safe_load(stage1_text or "{}") or {}
    mpc, planner = dict(data.get("mpc") or {}), dict(data.get("contact_planner") or {})
    overrides = {f"{group}.{key}": value
                 for group, fields in (yaml.safe_load(overrides_text or "{}") or {}).items()
                 for key, value in _flat(fields)}
    names = ["hand on the real foot"] if hand_polygon == "real" else []
    if mpc.pop("terminal", None) == "none":
        names.append("paper's Stage 1")
    if planner.pop("trigger", None) == "dcm":
        names.append("DCM trigger")
    label = ", ".join(names) or "default"
    others = [f"{key}={value}" for key, value in sorted({**mpc, **planner}.items())]
    others += [f"{key}={value}" for key, value in sorted(overrides.items())]
    return label + (f" ({', '.join(others)})" if others else "")


def _flat(fields: dict, prefix: str = ""):
    """``(dotted key, value)`` of a nested mapping's leaves."""
    for key, value in fields.items():
        if isinstance(value, dict):
            yield from _flat(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def settings_label(settings: dict) -> str:
    """:func:`stage1_label` of a results.json's ``settings``."""
    return stage1_label(settings["stage1"], settings.get("hand_polygon"),
                        settings.get("overrides", "{}"))


MODE_ORDER = ("default", "hand on the real foot", "DCM trigger", "paper's Stage 1")
"""The Stage-1 modes in the order the README table lists them (others after them)."""


def sweep_command(document: dict) -> str:
    """The ``drake-handmpc push-sweep`` command line that gives a push-sweep results.json
    (its grid and the settings that differ from the command's defaults)."""
    import shlex

    settings = document["settings"]
    cells = document["cells"]
    steps = sorted({c["recovery_steps"] for c in cells})
    phases = sorted({c["gait_phase"] for c in cells})
    parts = ["drake-handmpc", "push-sweep", "--plant", settings["plant"],
             "--distances", *[str(k) for k in steps], "--phases", *[f"{p:g}" for p in phases],
             "--force-max", f"{settings['force_max_n']:g}",
             "--force-tol", f"{settings['force_tol_n']:g}"]
    settle = settings["settle_s"]
    settle = settle if isinstance(settle, list) else [settle]
    if len(settle) == 1:  # several: the protocol's window per phase (no --settle)
        parts += ["--settle", f"{settle[0]:g}"]
    for flag, key, default in (("--push-duration", "push_duration_s", 0.1),
                               ("--mu", "mu", 1.0), ("--seed", "seed", 0)):
        if settings[key] != default:
            parts += [flag, f"{settings[key]:g}"]
    if settings["stage1"] not in ("", "{}"):
        parts += ["--stage1", settings["stage1"]]
    if settings.get("overrides", "{}") not in ("", "{}"):
        parts += ["--set", settings["overrides"]]
    if settings.get("hand_polygon") == "real":
        parts += ["--hand-polygon", "real"]
    grid = settings.get("monotonic_grid_points")
    if grid is not None and grid != MONOTONIC_GRID_POINTS:
        parts += ["--grid-points", str(grid)]
    if not any(c["without_hand"] for c in cells):
        parts += ["--baselines", "none"]
    elif not any(c["without_hand_paper"] for c in cells):
        parts += ["--baselines", "strongest"]
    return shlex.join(parts)


def _triple(rows: Sequence[dict], key: str, fmt: str) -> str:
    return " / ".join("-" if row.get(key) is None else format(row[key], fmt) for row in rows)


def _reasons(rows: Sequence[dict], side: str) -> str:
    """Per distance, the limit reasons of one side, ``name xN`` joined."""
    parts = []
    for row in rows:
        counts = row.get(f"limit_reasons_{side}") or {}
        parts.append(", ".join(f"{name.replace('_', ' ')} x{count}" if count > 1
                               else name.replace("_", " ") for name, count in counts.items())
                     or "-")
    return " / ".join(parts)


def with_baselines_of(document: dict, donor: dict) -> dict:
    """``document`` (a sweep run without baselines: ``--baselines none``) with the no-hand
    cases of ``donor`` (a sweep of the same plant and grid whose Stage-1 mode gives the
    same no-hand runs, e.g. the default mode for the DCM trigger: with the hand disabled
    the contact planner is inert) put into its cells, and ``per_distance`` recomputed."""
    import copy

    baselines = {(c["recovery_steps"], c["gait_phase"]): c for c in donor["cells"]}
    merged = copy.deepcopy(document)
    for cell in merged["cells"]:
        source = baselines.get((cell["recovery_steps"], cell["gait_phase"]))
        if source is None:
            continue
        for side in ("without_hand", "without_hand_paper"):
            cell[side] = copy.deepcopy(source[side])
        set_cell_gains(cell)
    merged["per_distance"] = per_distance_rows(merged["cells"])
    return merged


def _grid(document: dict) -> tuple:
    """A sweep's plant and its cells' (recovery steps, gait phase) pairs."""
    return (document["settings"]["plant"],
            tuple(sorted((c["recovery_steps"], c["gait_phase"]) for c in document["cells"])))


def with_default_baselines(documents: Sequence[dict]) -> list[tuple[dict, bool]]:
    """Per document, in order: the document itself or, for a sweep run without baselines
    (``--baselines none``), a copy with the no-hand cases of the default sweep among
    ``documents`` of its plant on the same cells (walls and gait phases;
    :func:`with_baselines_of`); and whether they were borrowed."""
    defaults = {_grid(d): d for d in documents if settings_label(d["settings"]) == "default"}
    out = []
    for document in documents:
        donor = defaults.get(_grid(document))
        borrow = donor is not None and donor is not document and not any(
            row["n_phases_complete"] for row in document["per_distance"])
        out.append((with_baselines_of(document, donor) if borrow else document, borrow))
    return out


def readme_table(documents: Sequence[dict]) -> str:
    """The README's push-sweep table (markdown) from push-sweep results.json documents:
    one row per plant and Stage-1 mode with the mean max impulses over the phases at the
    0 / 1 / 2-step walls, recovered within limits without and with the hand, their gain,
    the survived-at-all bracket beside them, and what failed first; the paper's gains in
    the last row, then each row's command and wall time."""
    from drake_handmpc.sweeps.push_protocol import PAPER_IMPROVEMENT_PERCENT

    def order(document):
        label = settings_label(document["settings"])
        phases = sorted({c["gait_phase"] for c in document["cells"]})
        return (document["settings"]["plant"] != "humanoid",
                MODE_ORDER.index(label) if label in MODE_ORDER else len(MODE_ORDER), label,
                phases)

    lines = [
        "| plant | Stage 1 | phases | without hand, N s (0 / 1 / 2 steps) | with hand, N s | "
        "gain, % | survived at all: without / with hand, N s; gain, % | paper-like "
        "baseline, N s; gain over it, % | what failed first: without hand | with hand |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    footnotes = []
    merged = with_default_baselines(documents)
    ranked = sorted(range(len(documents)), key=lambda i: order(documents[i]))
    for number, index in enumerate(ranked, start=1):
        command = sweep_command(documents[index])  # the sweep as it ran
        document, borrow = merged[index]
        borrowed = " (no-hand cases: the default's)" if borrow else ""
        rows = sorted(document["per_distance"], key=lambda row: row["recovery_steps"])
        settings = document["settings"]
        phases = sorted({c["gait_phase"] for c in document["cells"]})
        plant = {"lipm": "reduced model"}.get(settings["plant"], settings["plant"])
        survived = (f"{_triple(rows, 'survived_mean_max_impulse_without_hand_ns', '.1f')}; "
                    f"{_triple(rows, 'survived_mean_max_impulse_with_hand_ns', '.1f')}; "
                    f"{_triple(rows, 'survived_improvement_of_means_percent', '+.0f')}")
        incomplete = "" if document["n_recorded"] == document["n_cases"] else (
            f" ({document['n_recorded']} of {document['n_cases']} cases)")
        lines.append(
            f"| {plant} | {settings_label(settings)} [{number}] | {len(phases)} "
            f"({', '.join(f'{phase:g}' for phase in phases)})"
            f"{incomplete} | {_triple(rows, 'mean_max_impulse_without_hand_ns', '.1f')} | "
            f"{_triple(rows, 'mean_max_impulse_with_hand_ns', '.1f')} | "
            f"{_triple(rows, 'improvement_of_means_percent', '+.0f')} | {survived} | "
            f"{_triple(rows, 'mean_max_impulse_without_hand_paper_ns', '.1f')}; "
            f"{_triple(rows, 'improvement_over_paper_baseline_of_means_percent', '+.0f')} | "
            f"{_reasons(rows, 'without_hand')} | {_reasons(rows, 'with_hand')} |")
        timing = document.get("timing") or {}
        wall = timing.get("cases_wall_time_s")
        footnotes.append(f"[{number}] `{command}`" + (
            "" if wall is None else f" ({wall / 60.0:.0f} case-minutes)") + borrowed)
    paper = " / ".join(f"{PAPER_IMPROVEMENT_PERCENT[k]:+.0f}" for k in sorted(
        PAPER_IMPROVEMENT_PERCENT))
    lines.append(f"| paper (Fig. 4) | | | | | {paper} | | {paper} | | |")
    return "\n".join(lines + [""] + footnotes) + "\n"
