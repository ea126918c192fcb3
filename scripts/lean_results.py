"""Keep the tracked results/ lean: the policy of docs/repository.md, applied to this checkout.

    python scripts/lean_results.py            # dry run: what it would drop and compress
    python scripts/lean_results.py --apply    # do it, and stage it (git rm / git add)

Of every finished run's files (everything under results/ but the live runs of `LIVE`), it
removes the media (`.mp4`, `.mcap`: the reproduction's `video` and `mcap` steps remake them)
and the learning curves no doc shows (a run folder's fitness.png and archive.png: the run draws
them again from its log when it goes on),
stores each checkpoint.npz with its members deflated (the same arrays, read by np.load as
before), and replaces with NAME.gz (gzip) each evolution.jsonl and each CSV or JSON table above
`CAP` bytes, but the files commands read to tell what is done: postevaluation reports, and the
trials of a reproduction's own postevaluations (`reproduce` would redo those 2 x 1,200 trials).
The readers (swarmjoco.io.read_stored and its callers) read NAME.gz as NAME. It prints each
change and the tracked size of results/ by kind before and after; it never touches history.

This is housekeeping of the repository, not of the model, so it lives here and not in the
package (the wheel does not ship it).
"""

from __future__ import annotations

import argparse
import gzip
import io
import subprocess
import sys
import zipfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from swarmjoco.evolution.run import ARCHIVE_PLOT, CHECKPOINT, LOG, PLOT
from swarmjoco.io import COMPRESSED_SUFFIX, atomic_write_bytes
from swarmjoco.postevaluation import OUTPUT_FILES

ROOT = Path(__file__).resolve().parents[1]
RESULTS = "results"
# runs still going (they resume, and write their files as they go): never touched. A finished run
# extended later is live again: add its folder here until it has finished (docs/repository.md).
LIVE = ("results/recipe/", "results/control/")
CAP = 128 * 1024  # bytes: a finished run's CSV or JSON table above this is kept compressed
MEDIA = (".mp4", ".mcap")
TABLES = (".csv", ".json")
REPORT = OUTPUT_FILES["json"]  # postevaluation.json: plans and reproductions read it as it is
TRIALS = OUTPUT_FILES["trials"]
# a reproduction's postevaluate and reseed steps (swarmjoco.reproduction.steps) write here, in a
# folder that holds its commands.sh; `reproduce` takes their trials.csv missing for not done
REPRODUCTION_POSTEVALUATIONS = ("postevaluation", "postevaluation-seed1")
REPRODUCTION_MARK = "commands.sh"
# a finished run's learning curves: the run draws them again from its log when it goes on, and
# `swarmjoco compare` draws any run's; kept only where the docs show them
CURVES = (PLOT, ARCHIVE_PLOT)
DOCS = ("README.md", "docs")  # where a figure the docs show is named
TARGET = 40_000_000  # bytes: what the tracked results/ must stay under (tests/test_repository.py)


@dataclass(frozen=True)
class Change:
    """One file's change: "drop" it, "compress" it into `into` (NAME.gz), or "deflate" it."""

    action: str
    path: str  # relative to the checkout, posix
    before: int  # bytes tracked now
    after: int  # bytes tracked after (0 for a drop)
    into: str | None = None  # the file it becomes (compress)
    data: bytes | None = None  # the new contents (compress, deflate)


def is_live(path: str) -> bool:
    return path.startswith(LIVE)


def kind(path: str) -> str:
    """A file's kind for the size table: its extension, with ".gz" kept ("jsonl.gz")."""
    name = PurePosixPath(path).name
    if name.endswith(COMPRESSED_SUFFIX):
        return name.removesuffix(COMPRESSED_SUFFIX).rsplit(".", 1)[-1] + COMPRESSED_SUFFIX
    return name.rsplit(".", 1)[-1] if "." in name else "(none)"


def read_as_written(path: str, tracked: set[str]) -> bool:
    """Whether a command reads the file under its own name to tell what is done: a
    postevaluation report, or a reproduction's own postevaluation trials."""
    p = PurePosixPath(path)
    if p.name == REPORT:
        return True
    folder = p.parent
    return (
        p.name == TRIALS
        and folder.name in REPRODUCTION_POSTEVALUATIONS
        and str(folder.parent / REPRODUCTION_MARK) in tracked
    )


def gzipped(data: bytes) -> bytes:
    """gzip of `data`, the same bytes on every run (no name, no time in the header)."""
    out = gzip.compress(data, compresslevel=9, mtime=0)
    assert gzip.decompress(out) == data
    return out


def deflated(data: bytes) -> bytes | None:
    """The .npz `data` with every member deflated (the same members, names, dates and bytes);
    None if they are deflated already."""
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        members = [(m.filename, m.date_time, m.compress_type) for m in z.infolist()]
        contents = {name: z.read(name) for name, _, _ in members}
    if all(kind == zipfile.ZIP_DEFLATED for _, _, kind in members):
        return None
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as out:
        for name, date_time, _ in members:
            info = zipfile.ZipInfo(name, date_time)
            out.writestr(info, contents[name], zipfile.ZIP_DEFLATED, compresslevel=9)
    with zipfile.ZipFile(io.BytesIO(buf.getvalue())) as z:
        assert {m.filename: z.read(m) for m in z.infolist()} == contents
    return buf.getvalue()


def cited_text(root: Path) -> str:
    """The text of the docs (README.md and docs/*.md) of the checkout at `root`."""
    files = [root / DOCS[0], *sorted((root / DOCS[1]).glob("*.md"))]
    return "\n".join(f.read_text(encoding="utf-8") for f in files if f.is_file())


def plan(tracked: dict[str, int], root: Path) -> list[Change]:
    """The changes the policy makes to the tracked files `tracked` (path -> bytes) of the
    checkout at `root`, in path order; the live runs' files are never among them."""
    names = set(tracked)
    docs = cited_text(root)
    changes = []
    for path in sorted(tracked):
        if is_live(path) or not path.startswith(RESULTS + "/"):
            continue
        size, p = tracked[path], PurePosixPath(path)
        if p.suffix in MEDIA:
            changes.append(Change("drop", path, size, 0))
        elif p.name in CURVES and path.removeprefix(RESULTS + "/") not in docs and (
            str(p.parent / LOG) in names or str(p.parent / LOG) + COMPRESSED_SUFFIX in names
        ):
            changes.append(Change("drop", path, size, 0))  # a finished run's, no doc shows it
        elif p.name == CHECKPOINT:
            data = deflated((root / path).read_bytes())
            if data is not None:
                changes.append(Change("deflate", path, size, len(data), path, data))
        elif p.name == LOG or (
            p.suffix in TABLES and size > CAP and not read_as_written(path, names)
        ):
            data = gzipped((root / path).read_bytes())
            into = path + COMPRESSED_SUFFIX
            changes.append(Change("compress", path, size, len(data), into, data))
        elif p.name.endswith(COMPRESSED_SUFFIX) and path.removesuffix(COMPRESSED_SUFFIX) in names:
            # a plain file beside its .gz is newer (a step redone, a run gone on): the .gz goes,
            # and the plain file is compressed again above if the policy says so
            plain = path.removesuffix(COMPRESSED_SUFFIX)
            if not any(c.into == path for c in changes if c.path == plain):
                changes.append(Change("drop", path, size, 0))
    assert not any(is_live(c.path) or (c.into and is_live(c.into)) for c in changes)
    return changes


def tracked_files(root: Path) -> dict[str, int]:
    """The tracked files under results/ of the checkout at `root` (path -> bytes on disk)."""
    out = subprocess.run(
        ["git", "-C", str(root), "ls-files", "-z", "--", RESULTS],
        check=True, capture_output=True,
    ).stdout  # fmt: skip
    paths = [p for p in out.decode().split("\0") if p]
    return {p: (root / p).stat().st_size for p in paths if (root / p).is_file()}


def after(tracked: dict[str, int], changes: list[Change]) -> dict[str, int]:
    """The tracked files once `changes` are made."""
    out = dict(tracked)
    for c in changes:
        if c.action == "drop":
            out.pop(c.path)
        elif c.action == "deflate":
            out[c.path] = c.after
        else:
            out.pop(c.path)
            out[c.into] = c.after
    return out


def by_kind(files: dict[str, int]) -> Counter:
    sizes: Counter = Counter()
    for path, size in files.items():
        sizes[kind(path)] += size
    return sizes


def report(tracked: dict[str, int], changes: list[Change]) -> str:
    lines = []
    for c in changes:
        into = f" -> {PurePosixPath(c.into).name}" if c.action == "compress" else ""
        lines.append(
            f"{c.action:8} {c.path}{into}  {c.before / 1e3:,.0f} -> {c.after / 1e3:,.0f} kB"
        )
    new = after(tracked, changes)
    old_kinds, new_kinds = by_kind(tracked), by_kind(new)
    lines += ["", f"{'kind':10} {'before MB':>10} {'files':>6} {'after MB':>10} {'files':>6}"]
    count_old = Counter(kind(p) for p in tracked)
    count_new = Counter(kind(p) for p in new)
    for k in sorted(set(old_kinds) | set(new_kinds), key=lambda k: -old_kinds[k] - new_kinds[k]):
        lines.append(
            f"{k:10} {old_kinds[k] / 1e6:10.2f} {count_old[k]:6} {new_kinds[k] / 1e6:10.2f} "
            f"{count_new[k]:6}"
        )
    before_total, after_total = sum(tracked.values()), sum(new.values())
    lines.append(
        f"{'total':10} {before_total / 1e6:10.2f} {len(tracked):6} {after_total / 1e6:10.2f} "
        f"{len(new):6}"
    )
    counts = Counter(c.action for c in changes)
    lines.append(
        f"{counts['drop']} dropped, {counts['compress']} compressed, {counts['deflate']} "
        f"checkpoints deflated; results/ tracked {before_total / 1e6:.1f} MB -> "
        f"{after_total / 1e6:.1f} MB (target under {TARGET / 1e6:.0f} MB)"
    )
    return "\n".join(lines)


def git(root: Path, *args: str, paths: list[str]) -> None:
    if paths:
        subprocess.run(
            ["git", "-C", str(root), *args, "--pathspec-from-file=-", "--pathspec-file-nul"],
            input="\0".join(paths).encode(), check=True,
        )  # fmt: skip


def apply(root: Path, changes: list[Change]) -> None:
    """Write the new files, then stage the changes (the removed files leave the work tree)."""
    for c in changes:
        if c.data is not None:
            atomic_write_bytes(root / c.into, c.data)
    # -f: a file added but not yet committed goes too; its bytes are in the .gz written above
    # (gzipped() checked the round trip), and a dropped file's kind is one the policy drops
    git(root, "rm", "-q", "-f", paths=[c.path for c in changes if c.action != "deflate"])
    git(root, "add", paths=[c.into for c in changes if c.into is not None])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--apply", action="store_true", help="make the changes and stage them")
    p.add_argument("--root", type=Path, default=ROOT, help="the checkout (default: this one)")
    args = p.parse_args(argv)
    try:
        tracked = tracked_files(args.root)
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"error: {args.root}: not a git checkout ({exc})", file=sys.stderr)
        return 2
    changes = plan(tracked, args.root)
    print(report(tracked, changes))
    if not args.apply:
        print("dry run: nothing changed (--apply makes these changes)")
        return 0
    apply(args.root, changes)
    now = sum(tracked_files(args.root).values())
    print(f"applied: results/ tracked {now / 1e6:.1f} MB; commit the staged changes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
