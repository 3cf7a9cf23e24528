"""``ssao diff A B``: compare two images the way OpenImageIO's idiff does."""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
from pathlib import Path

from ssao.images import imagediff, io as images
from ssao.errors import UserError

EXIT_PASS = 0
EXIT_WARN = 1
EXIT_FAIL = 2
EXIT_BAD_INPUT = 3

_DESCRIPTION = """\
Compare two images numerically, with the semantics of OpenImageIO's idiff;
or two folders of images, matched by relative path.

Per channel the error is |A - B|.  A pixel "warns" if any of its channels
has an error above --warn and "fails" if any is above --fail.  The result
is FAIL if more than --failpercent % of the pixels fail or the max error
exceeds --hardfail; otherwise WARN if more than --warnpercent % of the
pixels warn or the max error exceeds --hardwarn; otherwise PASS.
"""

_EPILOG = """\
exit codes:
  0  PASS  images match within the thresholds
  1  WARN  warn thresholds exceeded, fail thresholds not
  2  FAIL  fail thresholds exceeded
  3  bad input: missing or unreadable file, images of different size,
     channel counts that cannot be reconciled, unwritable --diff-image,
     invalid option values; one line "error: ..." goes to stderr

folders (A and B both folders):
  Every image under A and B (.png .exr .tif .tiff .jpg .jpeg .hdr .bmp
  .webp, in subfolders too, hidden files left out) is matched by its path
  relative to its folder and compared as above.  An image on one side only,
  or a pair of different sizes or channels, counts as FAIL and is listed.
  The exit code is the worst pair's; one line per pair (largest error
  first), then a summary line.  A folder that does not exist, no images on
  either side or an unreadable image is bad input (exit 3).

report:
  --report PAGE.html writes a page with, for every pair that differs, B
  (the reference), A (the new image) and a heat map of |A - B| side by
  side, its metrics and the command that accepts A, sorted by error, with
  the summary line at the top; the images go to PAGE_files/ beside it.
  On bad input no page is written (an earlier one is left as it was).

details:
  Images are compared as stored (8-bit and 16-bit values are normalised
  to [0, 1], alpha is not premultiplied).  If one image has exactly one
  channel more than the other and that channel is alpha (RGBA vs RGB,
  YA vs Y), the alpha channel is ignored and a note is printed.
  Mean and RMS error are averaged over all pixels and channels; PSNR is
  20*log10(1/RMS) (peak 1.0; inf for identical images).  NaN matches
  NaN and inf matches inf of the same sign; any other non-finite pair is
  an infinite error that counts as over both thresholds.
  --diff-image writes clip(|A - B| * --scale, 0, 1), format chosen by
  extension (.png, .exr, .tif, .tiff), written atomically.
  With --json, one JSON object goes to stdout; infinite or NaN values
  (PSNR of identical images, hardfail default) are written as null.

examples:
  ssao diff out/ao.png reference_images/ao.png
  ssao diff after/ before/ --report out/report.html   # two ssao batch outputs
  ssao diff --fail 0.004 --failpercent 0.1 --warn 0.002 a.exr b.exr
  ssao diff --diff-image out/delta.png --scale 20 a.png b.png
"""


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if math.isnan(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0: {text!r}")
    return value


def _percent(text: str) -> float:
    value = _non_negative(text)
    if value > 100:
        raise argparse.ArgumentTypeError(f"must be a percentage in [0, 100]: {text!r}")
    return value


def _positive_finite(text: str) -> float:
    value = _non_negative(text)
    if value == 0 or math.isinf(value):
        raise argparse.ArgumentTypeError(f"must be a positive finite number: {text!r}")
    return value


def _make_usage_errors_exit_3(parser: argparse.ArgumentParser) -> None:
    """Usage errors of this subcommand: one ``error:`` line, exit 3.

    argparse's default exit status 2 would read as FAIL.  Unknown
    arguments are normally reported by the top-level parser (exit 2), so
    they are caught here, in the subcommand's own parse.
    """

    def error(message: str):
        parser.exit(EXIT_BAD_INPUT, f"error: {message} (see: {parser.prog} --help)\n")

    parse_known_args = parser.parse_known_args

    def parse_known_args_strict(args=None, namespace=None):
        namespace, extras = parse_known_args(args, namespace)
        if extras:
            error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace, extras

    parser.error = error
    parser.parse_known_args = parse_known_args_strict


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``diff`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "diff",
        help="compare two images (idiff semantics); exit 0 pass, 1 warn, 2 fail, 3 bad input",
        description=_DESCRIPTION,
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _make_usage_errors_exit_3(p)
    p.add_argument("image_a", metavar="A", help="first image or folder (e.g. the new render)")
    p.add_argument("image_b", metavar="B", help="second image or folder (e.g. the reference)")
    g = p.add_argument_group("thresholds (as idiff)")
    g.add_argument("--fail", type=_non_negative, default=imagediff.DEFAULT_FAIL, metavar="T",
                   help="failure threshold per channel (default: %(default)g)")
    g.add_argument("--failpercent", type=_percent, default=0.0, metavar="P",
                   help="allow this percentage of failing pixels (default: %(default)g)")
    g.add_argument("--hardfail", type=_non_negative, default=math.inf, metavar="T",
                   help="fail if any one value's error exceeds T (default: inf)")
    g.add_argument("--warn", type=_non_negative, default=imagediff.DEFAULT_WARN, metavar="T",
                   help="warning threshold per channel (default: %(default)g)")
    g.add_argument("--warnpercent", type=_percent, default=0.0, metavar="P",
                   help="allow this percentage of warning pixels (default: %(default)g)")
    g.add_argument("--hardwarn", type=_non_negative, default=math.inf, metavar="T",
                   help="warn if any one value's error exceeds T (default: inf)")
    o = p.add_argument_group("output")
    o.add_argument("--diff-image", metavar="OUT",
                   help="write the magnified absolute difference to OUT (.png/.exr/.tif)")
    o.add_argument("--scale", type=_positive_finite, default=imagediff.DEFAULT_SCALE, metavar="K",
                   help="magnification of --diff-image (default: %(default)g)")
    o.add_argument("--json", action="store_true",
                   help="print one JSON object instead of the text report")
    o.add_argument("--report", metavar="PAGE",
                   help="write an HTML page: reference, new image and heat map side by side per differing pair, "
                        "sorted by error (images in PAGE_files/)")
    p.set_defaults(func=run)
    return p


def _finite_or_none(value: float):
    return value if math.isfinite(value) else None


def _channel_name(names, index: int) -> str:
    if names is not None and index < len(names):
        return str(names[index])
    return f"channel {index}"


def _json_report(args, result: imagediff.DiffResult, names, note) -> dict:
    t = result.thresholds
    return {
        "a": args.image_a,
        "b": args.image_b,
        "verdict": result.verdict.name,
        "exit_code": int(result.verdict),
        "reason": result.reason(),
        "width": result.width,
        "height": result.height,
        "channels": [_channel_name(names, c) for c in range(result.channels)],
        "note": note,
        "mean_error": result.mean_error,
        "rms_error": result.rms_error,
        "psnr": _finite_or_none(result.psnr),
        "max_error": _finite_or_none(result.max_error),
        "worst": None if result.identical else {
            "x": result.max_x,
            "y": result.max_y,
            "channel": result.max_c,
            "channel_name": _channel_name(names, result.max_c),
        },
        "warn": {"threshold": t.warn, "pixels": result.n_warn, "percent": result.percent_warn},
        "fail": {"threshold": t.fail, "pixels": result.n_fail, "percent": result.percent_fail},
        "nonfinite": result.nonfinite,
        "thresholds": {
            "fail": t.fail,
            "warn": t.warn,
            "failpercent": t.failpercent,
            "warnpercent": t.warnpercent,
            "hardfail": _finite_or_none(t.hardfail),
            "hardwarn": _finite_or_none(t.hardwarn),
        },
        "diff_image": args.diff_image,
    }


def _fmt_values(arr, x: int, y: int) -> str:
    return ", ".join(f"{float(v):.6g}" for v in arr[y, x, :])


def _text_report(args, result: imagediff.DiffResult, a, b, names, note) -> str:
    lines = [f'Comparing "{args.image_a}" and "{args.image_b}"']
    chans = ", ".join(_channel_name(names, c) for c in range(result.channels))
    lines.append(f"  {result.width} x {result.height}, {result.channels} channel"
                 f"{'s' if result.channels != 1 else ''} ({chans})")
    if note:
        lines.append(f"  note: {note}")
    lines.append(f"  Mean error = {result.mean_error:.6g}")
    lines.append(f"  RMS error  = {result.rms_error:.6g}")
    lines.append(f"  Peak SNR   = {result.psnr:.6g} dB")
    max_line = f"  Max error  = {result.max_error:.6g}"
    if not result.identical:
        max_line += (f" @ ({result.max_x}, {result.max_y}, {_channel_name(names, result.max_c)})"
                     f"  values are {_fmt_values(a, result.max_x, result.max_y)}"
                     f" vs {_fmt_values(b, result.max_x, result.max_y)}")
    lines.append(max_line)
    t = result.thresholds
    lines.append(f"  {result.n_warn} pixels ({result.percent_warn:.3g}%) over warn {t.warn:g}")
    lines.append(f"  {result.n_fail} pixels ({result.percent_fail:.3g}%) over fail {t.fail:g}")
    if result.nonfinite:
        lines.append(f"  {result.nonfinite} values with mismatched NaN/inf")
    if args.diff_image:
        lines.append(f"  difference image (x{args.scale:g}) written to {args.diff_image}")
    lines.append(f"{result.verdict.name}: {result.reason()}")
    return "\n".join(lines)


def _compare(args):
    if args.diff_image:
        images.check_output_path(args.diff_image, inputs=(args.image_a, args.image_b))
    a, names_a = images.read_image_with_channels(args.image_a)
    b, names_b = images.read_image_with_channels(args.image_b)
    try:
        a, b, note = imagediff.align_channels(a, b, names_a, names_b)
    except imagediff.ImageMismatch as exc:
        raise UserError(str(exc)) from None
    names = names_a if len(names_a) == a.shape[2] else names_b
    result = imagediff.compare(
        a, b,
        fail=args.fail, warn=args.warn,
        failpercent=args.failpercent, hardfail=args.hardfail,
        warnpercent=args.warnpercent, hardwarn=args.hardwarn,
    )
    if args.diff_image:
        images.write_image(args.diff_image, imagediff.diff_image(a, b, scale=args.scale),
                           channel_names=names)
    return result, a, b, names, note


def _bad_input(exc) -> int:
    text = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
    if isinstance(exc, OSError) and exc.filename:
        text = f"{text}: {exc.filename}"
    message = " ".join(text.split())
    print(f"error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def run(args) -> int:
    """Run ``ssao diff``; returns the exit code (see the --help epilog)."""
    a_dir, b_dir = os.path.isdir(args.image_a), os.path.isdir(args.image_b)
    try:
        if args.report:
            _check_report_path(args.report)
        if a_dir or b_dir:
            return _run_folders(args, a_dir, b_dir)
        builder = _report_builder(args)
        try:
            result, a, b, names, note = _compare(args)
            if builder is not None:
                builder.add(_report_entry(os.path.basename(args.image_b), result, a, b, args.image_a, args.image_b))
                builder.commit(f"ssao diff {args.image_a} {args.image_b}", f"{result.verdict.name}: {result.reason()}")
        finally:
            if builder is not None:
                builder.abort()
    except (UserError, imagediff.ImageMismatch, OSError) as exc:
        return _bad_input(exc)
    if args.json:
        print(json.dumps(_json_report(args, result, names, note), allow_nan=False))
    else:
        print(_text_report(args, result, a, b, names, note))
        if args.report:
            print(f"report: {args.report}")
    return int(result.verdict)


# --- folders and the report --------------------------------------------------------------------

IMAGE_SUFFIXES = (".png", ".exr", ".tif", ".tiff", ".jpg", ".jpeg", ".hdr", ".bmp", ".webp")


def _check_report_path(path: str) -> None:
    if os.path.splitext(path)[1].lower() not in (".html", ".htm"):
        raise UserError(f"--report must name an .html page, got {path}")
    if os.path.isdir(path):
        raise UserError(f"--report names a folder: {path}")
    images.check_folder_creatable(os.path.dirname(os.path.abspath(path)))


def _report_builder(args):
    if not args.report:
        return None
    from ssao.images.report import ReportBuilder

    return ReportBuilder(Path(args.report))


def _images_under(folder: str, skip: Path | None) -> dict[str, Path]:
    """Relative path (with /) -> file, for every image under `folder`, hidden entries and the
    report's own image folder left out."""
    root = Path(folder)
    found = {}
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".")
                             and (skip is None or (here / d).resolve() != skip))
        for name in sorted(filenames):
            if not name.startswith(".") and os.path.splitext(name)[1].lower() in IMAGE_SUFFIXES:
                found[(here / name).relative_to(root).as_posix()] = here / name
    return found


def _report_entry(rel, result, a, b, path_a, path_b):
    from ssao.images.report import HEAT_SCALE, ReportEntry, heat_map

    t = result.thresholds
    metrics = [("max error", f"{result.max_error:.6g}"), ("at (x, y)", f"({result.max_x}, {result.max_y})"),
               ("mean error", f"{result.mean_error:.6g}"), ("RMS error", f"{result.rms_error:.6g}"),
               ("PSNR", "inf" if result.psnr == math.inf else f"{result.psnr:.2f} dB"),
               ("pixels over warn", f"{result.n_warn} ({result.percent_warn:.3g} %) over {t.warn:g}"),
               ("pixels over fail", f"{result.n_fail} ({result.percent_fail:.3g} %) over {t.fail:g}")]
    shown = {} if result.identical else {
        "reference (B)": b, "new (A)": a, f"difference (heat map, |A - B| x {HEAT_SCALE:g})": heat_map(a, b)}
    return ReportEntry(name=rel, verdict=result.verdict.name, reason=result.reason(), metrics=metrics,
                       images=shown, sort_error=result.max_error,
                       accept=None if result.identical else f"cp {shlex.quote(str(path_a))} {shlex.quote(str(path_b))}")


def _run_folders(args, a_dir: bool, b_dir: bool) -> int:
    from ssao.images.report import ReportEntry

    for path, is_dir in ((args.image_a, a_dir), (args.image_b, b_dir)):
        if not is_dir:
            if not os.path.exists(path):
                raise UserError(f"no such folder: {path}")
            raise UserError(f"{path} is a file but the other side is a folder: compare two files or two folders")
    if args.diff_image:
        raise UserError("--diff-image takes two images; for folders use --report")
    skip = None
    if args.report:
        from ssao.images.report import assets_dir_for

        skip = assets_dir_for(Path(args.report)).resolve()
    in_a, in_b = _images_under(args.image_a, skip), _images_under(args.image_b, skip)
    if not in_a and not in_b:
        raise UserError(f"no images in {args.image_a} or {args.image_b}")
    rows = []  # (rel, verdict name, reason, DiffResult or None)
    builder = _report_builder(args)
    try:
        for rel in sorted(set(in_a) | set(in_b)):
            pa, pb = in_a.get(rel), in_b.get(rel)
            if pa is None or pb is None:
                side = "B" if pb is None else "A"
                have = pa if pb is None else pb
                image = images.read_image(have)  # unreadable is bad input, also on one side
                reason = f"only in {'A' if side == 'B' else 'B'} (missing in {args.image_b if side == 'B' else args.image_a})"
                rows.append((rel, "MISSING", reason, None))
                if builder is not None:
                    accept = (f"cp {shlex.quote(str(pa))} {shlex.quote(str(Path(args.image_b) / rel))}" if pb is None
                              else f"rm {shlex.quote(str(pb))}")
                    builder.add(ReportEntry(rel, "MISSING", reason, [("max error", "-")],
                                            {"reference (B)": image if pa is None else None,
                                             "new (A)": image if pb is None else None},
                                            accept=accept, sort_error=math.inf))
                continue
            a, names_a = images.read_image_with_channels(pa)
            b, names_b = images.read_image_with_channels(pb)
            try:
                a, b, _ = imagediff.align_channels(a, b, names_a, names_b)
            except imagediff.ImageMismatch as exc:
                rows.append((rel, "MISMATCH", str(exc), None))
                if builder is not None:
                    builder.add(ReportEntry(rel, "MISMATCH", str(exc), [("max error", "-")],
                                            {"reference (B)": b, "new (A)": a},
                                            accept=f"cp {shlex.quote(str(pa))} {shlex.quote(str(pb))}",
                                            sort_error=math.inf))
                continue
            result = imagediff.compare(a, b, fail=args.fail, warn=args.warn, failpercent=args.failpercent,
                                       hardfail=args.hardfail, warnpercent=args.warnpercent, hardwarn=args.hardwarn)
            rows.append((rel, result.verdict.name, result.reason(), result))
            if builder is not None:
                builder.add(_report_entry(rel, result, a, b, pa, pb))
        summary, code = _folder_summary(args, rows, in_a, in_b)
        if builder is not None:
            builder.commit(f"ssao diff {args.image_a} {args.image_b}", summary)
    finally:
        if builder is not None:
            builder.abort()
    _print_folders(args, rows, summary, code)
    return code


def _order_key(row):
    rel, verdict, _, result = row
    err = math.inf if result is None else result.max_error
    return (-err, rel)


def _folder_summary(args, rows, in_a, in_b) -> tuple[str, int]:
    counts = {k: sum(1 for r in rows if r[1] == k) for k in ("FAIL", "WARN", "PASS", "MISSING", "MISMATCH")}
    identical = sum(1 for r in rows if r[3] is not None and r[3].identical)
    only_a = sum(1 for r in rows if r[1] == "MISSING" and r[0] not in in_b)  # missing in B
    only_b = counts["MISSING"] - only_a
    failed = counts["FAIL"] + counts["MISSING"] + counts["MISMATCH"]
    code = EXIT_FAIL if failed else EXIT_WARN if counts["WARN"] else EXIT_PASS
    worst_rel, worst_verdict, _, worst = min(rows, key=_order_key)
    parts = [f"{len(rows)} images: {counts['FAIL']} failed, {counts['WARN']} warned, {counts['PASS']} passed "
             f"({identical} identical)", f"{only_a} only in A, {only_b} only in B"]
    if counts["MISMATCH"]:
        parts.append(f"{counts['MISMATCH']} of different size or channels")
    if worst is None:
        parts.append(f"worst {worst_rel} ({'missing on one side' if worst_verdict == 'MISSING' else 'not comparable'})")
    elif not worst.identical:
        parts.append(f"worst {worst_rel} (max error {worst.max_error:.6g})")
    verdict = {EXIT_PASS: "PASS", EXIT_WARN: "WARN", EXIT_FAIL: "FAIL"}[code]
    return f"{verdict}: " + "; ".join(parts), code


def _print_folders(args, rows, summary, code) -> None:
    ordered = sorted(rows, key=_order_key)
    if args.json:
        pairs = []
        for rel, verdict, reason, r in ordered:
            item = {"path": rel, "verdict": verdict, "reason": reason}
            if r is not None:
                item.update(max_error=_finite_or_none(r.max_error), mean_error=r.mean_error, rms_error=r.rms_error,
                            psnr=_finite_or_none(r.psnr), fail_pixels=r.n_fail, warn_pixels=r.n_warn,
                            width=r.width, height=r.height)
            pairs.append(item)
        print(json.dumps({"a": args.image_a, "b": args.image_b, "summary": summary, "exit_code": code,
                          "pairs": pairs, "report": args.report}, allow_nan=False))
        return
    for rel, verdict, reason, r in ordered:
        numbers = "" if r is None else f"max {r.max_error:.6g}  mean {r.mean_error:.6g}  "
        print(f"{verdict:<8} {rel}  {numbers}({reason})")
    print(summary)
    if args.report:
        print(f"report: {args.report}")
