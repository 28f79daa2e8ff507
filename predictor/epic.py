"""Weak motion-code labels for EPIC-KITCHENS segments from their verbs, by the paper's Table II.

A segment gets a code only when its verb leads to exactly one code. The lookup, first match wins:

1. a hand-made label (the annotations' ``motion_code`` column, or a ``uid,motion_code`` file);
2. ``--verb-map``: the segment's verb, then its verb class's key (``verb,motion_code`` rows; an
   empty code or ``none`` leaves the verb out on purpose);
3. Table II (:func:`mcenv.codes_for`) for the segment's own verb (EPIC writes ``turn-on``,
   Table II ``turn on``: hyphens count as spaces), then for its verb class's key: EPIC's verb
   classes (``EPIC_verb_classes.csv``, ``EPIC_100_verb_classes.csv``) group synonyms under one
   key (``grab``, ``pick-up`` -> ``take``), and a verb without a ``verb_class`` finds its class
   through those synonyms.

A verb whose Table II rows carry several codes (``shake``, ``squeeze``, ``turn on``) is left out
with the codes named, as is a verb with no row. Table II's qualifiers that depend on the object
(``open (door)``, ``turn on (button)``) are not checked: these are weak labels.
"""

from __future__ import annotations

import csv
import os
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mcenv.taxonomy import MotionCode
from mcenv.verbs import VERB_TABLE, codes_for, normalise_verb
from predictor.data import ID_COLUMNS, AnnotationError, _literal_list, _read_csv, read_codes

COMPANIONS = {
    "verb_classes": {"epic100": "EPIC_100_verb_classes.csv", "epic55": "EPIC_verb_classes.csv"},
    "video_info": {"epic100": "EPIC_100_video_info.csv", "epic55": "EPIC_video_info.csv"},
}
"""The files EPIC publishes beside its annotations, per release: verb classes (numbered
differently in the two releases) and per-video metadata (the frame rate among it)."""

NO_CODE = ("", "none", "-")
"""``--verb-map`` codes that leave a verb out on purpose."""


@dataclass(frozen=True)
class VerbClass:
    """One EPIC verb class: its number, its key verb and every verb narrated for it."""

    id: int
    key: str
    verbs: tuple[str, ...]


@dataclass(frozen=True)
class Label:
    """The outcome for one segment: a code and where it came from, or why there is none."""

    uid: str
    verb: str
    verb_class: str
    code: MotionCode | None
    source: str = ""
    reason: str = ""


@dataclass
class Coverage:
    """What a labelling reached: segments, verb classes, codes, and the verbs left out."""

    segments: int
    labels: list[Label]
    classes_total: int
    by_source: Counter = field(default_factory=Counter)

    @property
    def labelled(self) -> list[Label]:
        return [lb for lb in self.labels if lb.code is not None]

    def class_counts(self) -> tuple[int, int, int]:
        """(classes all of whose segments are labelled, partly labelled, seen at all)."""
        done, seen = defaultdict(set), set()
        for lb in self.labels:
            seen.add(lb.verb_class)
            done[lb.verb_class].add(lb.code is not None)
        full = sum(1 for c in seen if done[c] == {True})
        part = sum(1 for c in seen if done[c] == {True, False})
        return full, part, len(seen)

    def codes(self) -> Counter:
        return Counter(str(lb.code) for lb in self.labelled)

    def left_out(self) -> list[tuple[int, str, str, list[str]]]:
        """(segments, verb class, why, its narrated verbs) for every class with segments left
        out, most segments first."""
        counts: Counter = Counter()
        verbs: dict[tuple[str, str], Counter] = defaultdict(Counter)
        for lb in self.labels:
            if lb.code is None:
                counts[lb.verb_class, lb.reason] += 1
                verbs[lb.verb_class, lb.reason][lb.verb] += 1
        return [
            (n, vc, why, [v for v, _ in verbs[vc, why].most_common()])
            for (vc, why), n in counts.most_common()
        ]


def _verb_list(text: str, path: Path, line: int) -> tuple[str, ...]:
    """A verb-class row's list of verbs (duplicates dropped, order kept)."""
    try:
        value = _literal_list(text, f"verb classes {path} line {line}: verbs", str)
    except ValueError as err:
        raise AnnotationError(str(err)) from err
    return tuple(dict.fromkeys(value))


def read_verb_classes(path: str | os.PathLike) -> dict[int, VerbClass]:
    """EPIC-55 (``verb_id,class_key,verbs``) or EPIC-100 (``id,key,instances``) verb classes."""
    path = Path(path)
    header, rows = _read_csv(path)
    formats = (("id", "key", "instances"), ("verb_id", "class_key", "verbs"))
    for id_col, key_col, list_col in formats:
        if {id_col, key_col, list_col} <= set(header):
            break
    else:
        raise AnnotationError(
            f"verb classes {path}: expected columns id,key,instances (EPIC-100) or "
            f"verb_id,class_key,verbs (EPIC-55), has {header}"
        )
    classes: dict[int, VerbClass] = {}
    for line, row in rows:
        try:
            number = int(row[id_col])
        except ValueError as err:
            raise AnnotationError(f"verb classes {path} line {line}: id {row[id_col]!r}") from err
        verbs = _verb_list(row[list_col], path, line)
        classes[number] = VerbClass(number, row[key_col].strip(), verbs)
    return classes


def read_verb_map(path: str | os.PathLike) -> dict[str, MotionCode | None]:
    """``verb,motion_code`` rows (verbs normalised like Table II's); ``none`` excludes a verb."""
    path = Path(path)
    header, rows = _read_csv(path)
    if not {"verb", "motion_code"} <= set(header):
        raise AnnotationError(f"verb map {path}: needs columns verb and motion_code, has {header}")
    out: dict[str, MotionCode | None] = {}
    for line, row in rows:
        verb = normalise_verb(row["verb"] or "")
        if not verb:
            raise AnnotationError(f"verb map {path} line {line}: empty verb")
        if verb in out:
            raise AnnotationError(f"verb map {path} line {line}: verb {verb!r} appears twice")
        text = (row["motion_code"] or "").strip()
        try:
            out[verb] = None if text.lower() in NO_CODE else MotionCode.parse(text)
        except ValueError as err:
            raise AnnotationError(f"verb map {path} line {line} ({verb}): {err}") from err
    return out


def companion(annotations: str | os.PathLike, kind: str) -> Path | None:
    """EPIC's ``kind`` file (:data:`COMPANIONS`) beside an annotation CSV, of its release
    (EPIC-100 names segments ``narration_id``, EPIC-55 ``uid``), or None."""
    path = Path(annotations)
    header, _ = _read_csv(path)
    release = "epic100" if "narration_id" in header else "epic55"
    candidate = path.parent / COMPANIONS[kind][release]
    return candidate if candidate.is_file() else None


def _table_text(codes: Sequence[MotionCode]) -> str:
    labels = {row.code: row.label for row in VERB_TABLE}
    return ", ".join(f"{c} ({labels[c]})" for c in codes)


class VerbCoder:
    """Looks verbs up: the verb map first, then Table II, for the verb and then its class key."""

    def __init__(
        self,
        classes: Mapping[int, VerbClass] | None = None,
        verb_map: Mapping[str, MotionCode | None] | None = None,
    ) -> None:
        self.classes = dict(classes or {})
        self.verb_map = dict(verb_map or {})
        self.class_of_verb: dict[str, VerbClass] = {}
        for vc in self.classes.values():
            for verb in (vc.key, *vc.verbs):
                self.class_of_verb.setdefault(normalise_verb(verb), vc)

    def verb_class(self, verb: str, number: int | None) -> VerbClass | None:
        """The class a segment names, else the one listing its verb among its synonyms."""
        if number is not None and number in self.classes:
            return self.classes[number]
        return self.class_of_verb.get(normalise_verb(verb))

    def lookup(self, verb: str, number: int | None = None) -> tuple[MotionCode | None, str, str]:
        """(code or None, source, why left out) for one narrated verb and its class number."""
        vc = self.verb_class(verb, number)
        candidates = [normalise_verb(verb)]
        if vc is not None and normalise_verb(vc.key) not in candidates:
            candidates.append(normalise_verb(vc.key))
        candidates = [c for c in candidates if c]
        for name in candidates:
            if name in self.verb_map:
                code = self.verb_map[name]
                if code is None:
                    return None, "", f"excluded by the verb map ({name})"
                return code, f"verb-map:{name}", ""
        for name in candidates:
            codes = codes_for(name)
            if len(codes) == 1:
                return codes[0], f"table:{name}", ""
            if codes:
                return None, "", f"several codes in Table II for {name!r}: {_table_text(codes)}"
        return None, "", "no row in Table II"


def weak_labels(
    annotations: str | os.PathLike,
    coder: VerbCoder,
    hand: Mapping[str, MotionCode] | None = None,
) -> Coverage:
    """A label (or the reason for none) for every segment of an EPIC annotation CSV."""
    path = Path(annotations)
    header, rows = _read_csv(path)
    id_column = next((c for c in ID_COLUMNS if c in header), None)
    if id_column is None or "verb" not in header:
        raise AnnotationError(
            f"annotations {path}: needs a uid (or narration_id) and a verb column, has {header}"
        )
    hand = dict(hand or {})
    labels, seen = [], set()
    for line, row in rows:
        uid = (row[id_column] or "").strip()
        if not uid or uid in seen:
            raise AnnotationError(f"annotations {path} line {line}: uid {uid!r} empty or repeated")
        seen.add(uid)
        verb = (row.get("verb") or "").strip()
        number = _int_or_none(row.get("verb_class"), path, line)
        vc = coder.verb_class(verb, number)
        class_name = vc.key if vc is not None else normalise_verb(verb)
        written = (row.get("motion_code") or "").strip()
        if uid in hand or written:
            try:
                code = hand[uid] if uid in hand else MotionCode.parse(written)
            except ValueError as err:
                raise AnnotationError(f"annotations {path} line {line}: {err}") from err
            labels.append(Label(uid, verb, class_name, code, "hand"))
            continue
        code, source, reason = coder.lookup(verb, number)
        labels.append(Label(uid, verb, class_name, code, source, reason))
    unknown = sorted(set(hand) - seen)
    if unknown:
        raise AnnotationError(f"hand labels: {len(unknown)} uids not in {path}: {unknown[:5]}")
    by_source = Counter(lb.source.split(":")[0] for lb in labels if lb.code is not None)
    return Coverage(len(labels), labels, len(coder.classes), by_source)


def _int_or_none(text: str | None, path: Path, line: int) -> int | None:
    text = (text or "").strip()
    if not text:
        return None
    try:
        return int(text)
    except ValueError as err:
        raise AnnotationError(f"annotations {path} line {line}: verb_class {text!r}") from err


def write_labels(labels: Iterable[Label], out: str | os.PathLike, id_column: str = "uid") -> Path:
    """``uid,motion_code,source`` for the labelled segments, written atomically."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow([id_column, "motion_code", "source"])
        for lb in labels:
            if lb.code is not None:
                writer.writerow([lb.uid, str(lb.code), lb.source])
    os.replace(tmp, out)
    return out


def coverage_report(cov: Coverage, limit: int = 0) -> str:
    """Coverage lines, then every verb left out (or the first ``limit``) with its reason."""
    n = len(cov.labelled)
    full, part, seen = cov.class_counts()
    codes = cov.codes()
    table_codes = {row.code for row in VERB_TABLE}
    sources = ", ".join(f"{k} {v}" for k, v in sorted(cov.by_source.items()))
    lines = [
        f"segments labelled: {n}/{cov.segments} ({100 * n / max(1, cov.segments):.1f}%)"
        + (f"; by {sources}" if sources else ""),
        f"verb classes: {full} of {seen} present labelled on every segment, {part} partly"
        + (f" ({cov.classes_total} in the class file)" if cov.classes_total else ""),
        f"codes reached: {len(codes)} ({len(table_codes & {MotionCode.parse(c) for c in codes})}"
        f" of Table II's {len(table_codes)})",
    ]
    lines += [f"  {code}  {count}" for code, count in sorted(codes.items(), key=lambda x: -x[1])]
    left = cov.left_out()
    if left:
        shown = left[:limit] if limit else left
        lines.append(
            f"left out: {sum(row[0] for row in left)} segments in {len(left)} verb classes "
            "(segments, class, why, narrated verbs):"
        )
        for count, vc, why, verbs in shown:
            listed = ", ".join(verbs[:6])
            listed += f", ... ({len(verbs)} verbs)" if len(verbs) > 6 else ""
            lines.append(f"  {count:6d}  {vc or '(no verb)'}: {why} [{listed}]")
        if len(shown) < len(left):
            lines.append(f"  ... {len(left) - len(shown)} more classes (--show-all lists them)")
    return "\n".join(lines)


def label_file(
    annotations: str | os.PathLike,
    out: str | os.PathLike,
    verb_classes: str | os.PathLike | None = None,
    verb_map: str | os.PathLike | None = None,
    hand_labels: str | os.PathLike | None = None,
) -> Coverage:
    """The ``epic-codes`` command's work: label ``annotations`` and write ``out``.

    The verb classes default to EPIC's class file beside the annotations (EPIC-100's for a
    ``narration_id`` CSV, else EPIC-55's).
    """
    header, _ = _read_csv(Path(annotations))
    if verb_classes is None:
        verb_classes = companion(annotations, "verb_classes")
    classes = read_verb_classes(verb_classes) if verb_classes is not None else {}
    mapping = read_verb_map(verb_map) if verb_map is not None else {}
    hand = read_codes(hand_labels) if hand_labels is not None else {}
    cov = weak_labels(annotations, VerbCoder(classes, mapping), hand)
    id_column = next(c for c in ID_COLUMNS if c in header)
    write_labels(cov.labels, out, id_column)
    return cov
