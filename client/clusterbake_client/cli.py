"""The command line: ``clusterbake-client [--url URL] [--token T] COMMAND ...``.

Exit codes: 0 ok, 2 bad usage or a refused scene/options (also 401, 404), 3 server busy after
the retries, 4 server unreachable, 5 a bake that failed or was cancelled (or a 5xx). With
``--json`` every command prints exactly one JSON object on stdout (errors too).
"""

from __future__ import annotations

import argparse
import fnmatch
import glob
import json
import os
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, TextIO

from . import __version__
from .client import DEFAULT_URL, BakeResult, Client, ProgressCallback
from .errors import (BadOptions, BadScene, Busy, ClusterbakeError, NotFound, Unauthorized,
                     Unreachable)
from .options import build_options

EXIT_OK, EXIT_USAGE, EXIT_BUSY, EXIT_UNREACHABLE, EXIT_FAILED = 0, 2, 3, 4, 5
SCENE_SUFFIXES = (".glb", ".gltf")


class UsageError(Exception):
    """Bad command-line usage found after parsing (exit 2)."""


def exit_code_for(error: BaseException) -> int:
    """The exit code a script sees for `error`."""
    if isinstance(error, (UsageError, BadScene, BadOptions, Unauthorized, NotFound)):
        return EXIT_USAGE
    if isinstance(error, Busy):
        return EXIT_BUSY
    if isinstance(error, Unreachable):
        return EXIT_UNREACHABLE
    return EXIT_FAILED  # BakeFailed, ServerError, anything else the server said


def describe_error(error: BaseException) -> Dict[str, Any]:
    if isinstance(error, ClusterbakeError):
        return error.to_dict()
    return {"type": type(error).__name__, "status": None, "code": "usage",
            "message": str(error), "details": {}}


# ---- progress ----------------------------------------------------------------------------------

def _format_eta(eta: Optional[float]) -> str:
    if eta is None:
        return "eta ?"
    eta = max(0.0, float(eta))
    if eta >= 60:
        return f"eta {int(eta // 60)}m{int(eta % 60):02d}s"
    return f"eta {eta:.1f}s"


class ProgressBar:
    """One bake's progress on stderr: the engine's stage, its fraction and its ETA (a tqdm bar;
    plain lines when tqdm is missing). Usable as the library's progress callback."""

    def __init__(self, label: str, enabled: bool, stream: TextIO = sys.stderr) -> None:
        self.enabled = enabled
        self.stream = stream
        self.label = label
        self._bar: Any = None
        self._last_line = ""
        if not enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:  # pragma: no cover - tqdm is a declared dependency
            tqdm = None
        if tqdm is not None:
            self._bar = tqdm(total=100, file=stream, desc=label, leave=True, dynamic_ncols=True,
                             bar_format="{percentage:3.0f}%|{bar}| {desc}")

    def __call__(self, stage: str, fraction: float, eta: Optional[float]) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.set_description_str(f"{self.label}: {stage}, {_format_eta(eta)}",
                                          refresh=False)
            self._bar.n = round(100 * max(0.0, min(1.0, fraction)), 1)
            self._bar.refresh()
        else:
            line = f"{self.label} [{stage}] {100 * fraction:5.1f}% {_format_eta(eta)}"
            if line != self._last_line:
                print(line, file=self.stream, flush=True)
                self._last_line = line

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _progress_enabled(args: argparse.Namespace) -> bool:
    if args.progress is not None:
        return bool(args.progress)
    return sys.stderr.isatty()


# ---- output ------------------------------------------------------------------------------------

def _emit(args: argparse.Namespace, payload: Dict[str, Any], text: Optional[str]) -> None:
    if args.json:
        print(json.dumps(payload, default=str), flush=True)
    elif text:
        print(text, flush=True)


def _summary(report: Dict[str, Any]) -> str:
    parts = []
    if "triangles" in report:
        parts.append(f"{report['triangles']} triangles")
    if "links" in report:
        parts.append(f"{report['links']} links")
    if isinstance(report.get("error_estimate"), (int, float)):
        parts.append(f"error estimate {report['error_estimate']:.4g}")
    if isinstance(report.get("seconds"), (int, float)):
        parts.append(f"{report['seconds']:.2f} s")
    return ", ".join(parts)


def _write_side_outputs(args: argparse.Namespace, result: BakeResult) -> None:
    if getattr(args, "report", None):
        Path(args.report).write_text(json.dumps(result.report, indent=2) + "\n")


def _result_payload(command: str, result: BakeResult, extra: Dict[str, Any]) -> Dict[str, Any]:
    return {"ok": True, "command": command, "id": result.id,
            "output": str(result.path) if result.path else None,
            "preview": str(result.preview_path) if result.preview_path else None,
            "bytes": len(result.glb), "report": result.report, **extra}


def _options(args: argparse.Namespace) -> Dict[str, Any]:
    return build_options(eps=args.eps, sky=args.sky, emission=args.emission or (),
                         option=args.option or (), options_json=args.options_json)


# ---- commands ----------------------------------------------------------------------------------

def cmd_bake(client: Client, args: argparse.Namespace) -> int:
    options = _options(args)
    bar = ProgressBar(Path(args.input).name, _progress_enabled(args))
    try:
        result = client.bake(args.input, out=args.output, options=options, progress=bar,
                             timeout=args.wait_timeout, fetch_preview=bool(args.preview),
                             preview_out=args.preview)
    finally:
        bar.close()
    _write_side_outputs(args, result)
    _emit(args, _result_payload("bake", result, {"input": args.input}),
          f"baked {args.input} -> {args.output}: {_summary(result.report)}")
    return EXIT_OK


def cmd_relight(client: Client, args: argparse.Namespace) -> int:
    options = _options(args)
    bar = ProgressBar(args.scene_id[:12], _progress_enabled(args))
    try:
        result = client.relight(args.scene_id, options, wait=True, out=args.output,
                                progress=bar, timeout=args.wait_timeout,
                                fetch_preview=bool(args.preview), preview_out=args.preview)
    finally:
        bar.close()
    assert isinstance(result, BakeResult)
    _write_side_outputs(args, result)
    relight = result.report.get("relight") or {}
    _emit(args, _result_payload("relight", result, {"scene_id": args.scene_id}),
          f"relit {args.scene_id} -> {args.output}: {_summary(result.report)}"
          f"{' (links reused)' if relight.get('links_reused') else ''}")
    return EXIT_OK


def cmd_submit(client: Client, args: argparse.Namespace) -> int:
    job = client.submit(args.input, _options(args))
    _emit(args, {"ok": True, "command": "submit", "id": job.id, "state": job.state,
                 "input": args.input}, job.id)
    return EXIT_OK


def _status_text(status: Any) -> str:
    eta = "" if status.finished else f" {_format_eta(status.eta_s)}"
    text = f"{status.id} {status.state} [{status.stage}] {100 * status.fraction:.1f}%{eta}"
    if status.error:
        text += f"\n  error {status.error.get('code')}: {status.error.get('message')}"
    if status.report:
        text += f"\n  {_summary(status.report)}"
    return text


def cmd_status(client: Client, args: argparse.Namespace) -> int:
    status = client.status(args.id)
    _emit(args, {"ok": True, "command": "status", **status.raw}, _status_text(status))
    return EXIT_OK


def cmd_wait(client: Client, args: argparse.Namespace) -> int:
    bar = ProgressBar(args.id[:12], _progress_enabled(args))
    try:
        status = client.wait(args.id, bar, timeout=args.wait_timeout)
    finally:
        bar.close()
    payload: Dict[str, Any] = {"ok": True, "command": "wait", **status.raw}
    if args.output:
        client.result(args.id, args.output)
        payload["output"] = args.output
    if args.preview:
        client.preview(args.id, args.preview)
        payload["preview"] = args.preview
    if args.report:
        Path(args.report).write_text(json.dumps(status.report, indent=2) + "\n")
    _emit(args, payload, _status_text(status))
    return EXIT_OK


def cmd_cancel(client: Client, args: argparse.Namespace) -> int:
    answer = client.cancel(args.id)
    text = (f"{args.id} cancel requested ({answer.get('state')})"
            if answer.get("cancel_requested") else f"{args.id} deleted")
    _emit(args, {"ok": True, "command": "cancel", **answer}, text)
    return EXIT_OK


def cmd_upload(client: Client, args: argparse.Namespace) -> int:
    scene_id = client.upload(args.input)
    info = dict(client.last_upload or {})
    _emit(args, {"ok": True, "command": "upload", **info, "scene_id": scene_id,
                 "input": args.input}, scene_id)
    return EXIT_OK


def cmd_health(client: Client, args: argparse.Namespace) -> int:
    answer = client.health()
    _emit(args, {"ok": True, "command": "health", "url": client.url, **answer},
              f"{client.url}: {answer.get('status', answer)}")
    return EXIT_OK


# ---- batch -------------------------------------------------------------------------------------

def expand_inputs(items: Sequence[str]) -> List[Path]:
    """Scene files of the batch: a folder's .glb/.gltf files (recursively), a glob's matches,
    or a file named as it is; in order, without duplicates."""
    found: List[Path] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            matches = sorted(p for p in path.rglob("*")
                             if p.suffix.lower() in SCENE_SUFFIXES and p.is_file())
        elif glob.has_magic(item):
            matches = sorted(Path(p) for p in glob.glob(item, recursive=True)
                             if Path(p).suffix.lower() in SCENE_SUFFIXES and Path(p).is_file())
        else:
            matches = [path]  # a missing file fails on its own row
        for match in matches:
            if match not in found:
                found.append(match)
    return found


def output_names(files: Sequence[Path]) -> List[str]:
    """An output stem per input: its own stem, or parent_stem where stems collide."""
    stems = [f.stem for f in files]
    names: List[str] = []
    for f, stem in zip(files, stems):
        name = stem if stems.count(stem) == 1 else f"{f.parent.name}_{stem}"
        while name in names:
            name += "_"
        names.append(name)
    return names


def _file_options(base: Dict[str, Any], path: Path, rules: Sequence[tuple]) -> Dict[str, Any]:
    options = dict(base)
    for pattern, extra in rules:
        if fnmatch.fnmatch(path.name, pattern) or fnmatch.fnmatch(str(path), pattern):
            for key, value in extra.items():
                if value is None:  # null removes a common option for these files
                    options.pop(key, None)
                else:
                    options[key] = value
    return options


def _parse_file_options(items: Sequence[str]) -> List[tuple]:
    rules = []
    for item in items:
        pattern, eq, text = item.partition("=")
        try:
            extra = json.loads(text) if eq else None
        except ValueError:
            extra = None
        if not pattern or not isinstance(extra, dict):
            raise UsageError(f"--file-options expects PATTERN=JSON_OBJECT, got '{item}'")
        rules.append((pattern, extra))
    return rules


def _table(rows: List[Dict[str, Any]]) -> str:
    headers = ["file", "triangles", "seconds", "links", "error estimate", "status"]

    def cell(row: Dict[str, Any], key: str) -> str:
        value = row.get(key)
        if value is None:
            return "-"
        if key == "seconds":
            return f"{value:.2f}"
        if key == "error_estimate":
            return f"{value:.4g}"
        return str(value)

    keys = ["file", "triangles", "seconds", "links", "error_estimate", "status"]
    body = [[cell(r, k) for k in keys] for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(headers)]
    right = {1, 2, 3, 4}

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.rjust(w) if i in right else c.ljust(w)
                         for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    out = [line(headers), line(["-" * w for w in widths])] + [line(b) for b in body]
    return "\n".join(out)


class _BatchProgress:
    """The overall bar: the sum of every file's fraction, out of the number of files."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.fractions: Dict[int, float] = {}
        self.lock = threading.Lock()
        self.ok = self.failed = 0
        self.bar: Any = None
        if enabled:
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=total, file=sys.stderr, desc="batch", unit="scene",
                                dynamic_ncols=True,
                                bar_format="{desc} {n:.1f}/{total} |{bar}| "
                                           "{elapsed}<{remaining}{postfix}")
            except ImportError:  # pragma: no cover
                self.bar = None

    def callback(self, index: int) -> ProgressCallback:
        def update(stage: str, fraction: float, eta: Optional[float]) -> None:
            with self.lock:
                self.fractions[index] = fraction
                self._refresh()
        return update

    def finished(self, index: int, ok: bool) -> None:
        with self.lock:
            self.fractions[index] = 1.0
            if ok:
                self.ok += 1
            else:
                self.failed += 1
            self._refresh()

    def _refresh(self) -> None:
        if self.bar is None:
            return
        self.bar.n = round(sum(self.fractions.values()), 2)
        self.bar.set_postfix_str(f"ok {self.ok}, failed {self.failed}", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def cmd_batch(client: Client, args: argparse.Namespace) -> int:
    files = expand_inputs(args.inputs)
    if not files:
        raise UsageError("no .glb or .gltf files in " + " ".join(args.inputs))
    base = _options(args)
    rules = _parse_file_options(args.file_options or [])
    outdir = Path(args.output)
    outdir.mkdir(parents=True, exist_ok=True)
    names = output_names(files)
    progress = _BatchProgress(len(files), _progress_enabled(args))
    rows: List[Optional[Dict[str, Any]]] = [None] * len(files)

    def one(index: int) -> None:
        path, name = files[index], names[index]
        row: Dict[str, Any] = {"file": str(path), "output": None, "triangles": None,
                               "seconds": None, "links": None, "error_estimate": None,
                               "status": "failed", "error": None, "exit_code": EXIT_FAILED}
        started = time.monotonic()
        try:
            out = outdir / f"{name}.glb"
            result = client.bake(path, out=out, options=_file_options(base, path, rules),
                                 progress=progress.callback(index), timeout=args.wait_timeout,
                                 fetch_preview=args.previews,
                                 preview_out=outdir / f"{name}.png" if args.previews else None)
            (outdir / f"{name}.report.json").write_text(json.dumps(result.report, indent=2))
            report = result.report
            row.update(output=str(out), triangles=report.get("triangles"),
                       seconds=report.get("seconds", time.monotonic() - started),
                       links=report.get("links"), error_estimate=report.get("error_estimate"),
                       status="ok", exit_code=EXIT_OK, id=result.id)
        except (ClusterbakeError, OSError) as e:
            row.update(seconds=time.monotonic() - started, error=describe_error(e),
                       exit_code=exit_code_for(e),
                       status=f"failed: {getattr(e, 'code', '') or type(e).__name__}")
        rows[index] = row
        progress.finished(index, row["status"] == "ok")

    try:
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            list(pool.map(one, range(len(files))))
    finally:
        progress.close()
    done = [r for r in rows if r is not None]
    failed = [r for r in done if r["status"] != "ok"]
    code = max((r["exit_code"] for r in failed), default=EXIT_OK)
    payload = {"ok": not failed, "command": "batch", "output_dir": str(outdir),
               "succeeded": len(done) - len(failed), "failed": len(failed), "results": done,
               "exit_code": code}
    text = _table(done)
    for r in failed:
        text += f"\n{r['file']}: {r['error']['type']}: {r['error']['message']}"
    text += f"\n{len(done) - len(failed)} of {len(done)} succeeded"
    _emit(args, payload, text)
    return code


# ---- parsing -----------------------------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error under --json is one JSON object on stdout too."""

    json_mode = False

    def error(self, message: str) -> "NoReturn":  # type: ignore[name-defined]  # noqa: F821
        if _Parser.json_mode:
            print(json.dumps({"ok": False, "command": self.prog.split()[-1],
                              "error": {"type": "UsageError", "status": None, "code": "usage",
                                        "message": message, "details": {}},
                              "exit_code": EXIT_USAGE}), flush=True)
            sys.exit(EXIT_USAGE)
        super().error(message)


def _add_common(parser: argparse.ArgumentParser, top: bool) -> None:
    # On the top parser and on every command, so that they may come before or after it.
    default = (lambda value: value) if top else (lambda value: argparse.SUPPRESS)
    parser.add_argument("--url", default=default(os.environ.get("CLUSTERBAKE_URL") or
                                                 DEFAULT_URL),
                        help="server URL (default $CLUSTERBAKE_URL or %s)" % DEFAULT_URL)
    parser.add_argument("--token", default=default(os.environ.get("CLUSTERBAKE_TOKEN")),
                        help="bearer token (default $CLUSTERBAKE_TOKEN)")
    parser.add_argument("--json", action="store_true", default=default(False),
                        help="print one JSON object on stdout")
    parser.add_argument("--timeout", type=float, default=default(120.0),
                        help="seconds per HTTP request (default 120)")
    parser.add_argument("--retries", type=int, default=default(5),
                        help="retries on 429/503 and connection errors (default 5)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--progress", dest="progress", action="store_true",
                       default=default(None), help="show progress bars (default: on a tty)")
    group.add_argument("--no-progress", dest="progress", action="store_false",
                       default=default(None), help="no progress bars")


def _add_bake_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("bake options (the server's keys: GET /v1/options)")
    group.add_argument("--eps", type=float, help="refinement tolerance (server default 0.002)")
    group.add_argument("--sky", metavar="R,G,B", help="uniform sky radiance")
    group.add_argument("--emission", metavar="NAME=R,G,B", action="append",
                       help="emission of the material NAME (repeatable)")
    group.add_argument("--option", metavar="KEY=JSON", action="append",
                       help="any server option, e.g. --option threads=1 (repeatable)")
    group.add_argument("--options-json", metavar="JSON", help="a whole options object")
    group.add_argument("--wait-timeout", type=float, metavar="S",
                       help="give up waiting for the bake after S seconds")


def _add_outputs(parser: argparse.ArgumentParser, required: bool) -> None:
    parser.add_argument("-o", "--output", required=required, metavar="OUT",
                        help="where to write the baked GLB")
    parser.add_argument("--report", metavar="R.json", help="write the bake's report here")
    parser.add_argument("--preview", metavar="P.png", help="write the preview PNG here")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="clusterbake-client",
                     description="Client of clusterbake-server: bake glTF scenes, queue and "
                                 "follow bakes, re-light stored scenes, bake many at once.",
                     epilog="exit codes: 0 ok, 2 bad usage or bad scene/options, 3 server busy "
                            "after retries, 4 unreachable, 5 failed bake")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    _add_common(parser, top=True)
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.required = True

    def command(name: str, help_text: str) -> argparse.ArgumentParser:
        sub = commands.add_parser(name, help=help_text, description=help_text)
        _add_common(sub, top=False)
        return sub

    p = command("bake", "bake a scene and wait (queued, polled, with a progress bar)")
    p.add_argument("input", help=".glb or .gltf (files beside a .gltf are packed in)")
    _add_outputs(p, True)
    _add_bake_options(p)
    p.set_defaults(run=cmd_bake)

    p = command("submit", "queue a bake; prints its id")
    p.add_argument("input")
    _add_bake_options(p)
    p.set_defaults(run=cmd_submit)

    p = command("status", "a bake's state, progress and report")
    p.add_argument("id")
    p.set_defaults(run=cmd_status)

    p = command("wait", "wait for a bake (progress bar); optionally fetch its outputs")
    p.add_argument("id")
    _add_outputs(p, False)
    p.add_argument("--wait-timeout", type=float, metavar="S")
    p.set_defaults(run=cmd_wait)

    p = command("cancel", "cancel a queued or running bake (or forget a finished one)")
    p.add_argument("id")
    p.set_defaults(run=cmd_cancel)

    p = command("upload", "store a scene on the server; prints its scene id")
    p.add_argument("input")
    p.set_defaults(run=cmd_upload)

    p = command("relight", "bake a stored scene again with new light, and wait")
    p.add_argument("scene_id")
    _add_outputs(p, True)
    _add_bake_options(p)
    p.set_defaults(run=cmd_relight)

    p = command("batch", "bake many scenes, N at a time; a summary table")
    p.add_argument("inputs", nargs="+", metavar="DIR_OR_GLOB",
                   help="folders (their .glb/.gltf files), globs or files")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    p.add_argument("--jobs", "-j", type=int, default=2, metavar="N",
                   help="bakes in flight at once (default 2)")
    p.add_argument("--file-options", action="append", metavar="PATTERN=JSON",
                   help="extra options for files whose name (or path) matches PATTERN, "
                        "e.g. 'CornellBox*={\"emission\": {\"Light\": [17, 12, 4]}, "
                        "\"sky\": null}' (null drops a common option; repeatable)")
    p.add_argument("--previews", action="store_true", help="also write OUTDIR/NAME.png")
    _add_bake_options(p)
    p.set_defaults(run=cmd_batch)

    p = command("health", "is the server up? (GET /healthz)")
    p.set_defaults(run=cmd_health)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    _Parser.json_mode = "--json" in argv
    args = build_parser().parse_args(argv)
    client = Client(args.url, args.token, timeout=args.timeout, retries=args.retries)
    try:
        return int(args.run(client, args))
    except (ClusterbakeError, UsageError, OSError) as e:
        code = exit_code_for(e)
        if args.json:
            print(json.dumps({"ok": False, "command": args.command, "error": describe_error(e),
                              "exit_code": code}, default=str), flush=True)
        else:
            print(f"clusterbake-client: {type(e).__name__}: {e}", file=sys.stderr)
        return code
    except KeyboardInterrupt:
        print("clusterbake-client: interrupted", file=sys.stderr)
        return 130
    finally:
        client.close()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
