"""``ssao diff A B``: compare two images the way OpenImageIO's idiff does."""

from __future__ import annotations

import argparse
import json
import math
import sys

from ssao import imagediff, images
from ssao.errors import UserError

EXIT_PASS = 0
EXIT_WARN = 1
EXIT_FAIL = 2
EXIT_BAD_INPUT = 3

_DESCRIPTION = """\
Compare two images numerically, with the semantics of OpenImageIO's idiff.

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
    p.add_argument("image_a", metavar="A", help="first image (e.g. the new render)")
    p.add_argument("image_b", metavar="B", help="second image (e.g. the reference)")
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


def run(args) -> int:
    """Run ``ssao diff``; returns the exit code (see the --help epilog)."""
    try:
        result, a, b, names, note = _compare(args)
    except (UserError, imagediff.ImageMismatch, OSError) as exc:
        text = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        if isinstance(exc, OSError) and exc.filename:
            text = f"{text}: {exc.filename}"
        message = " ".join(text.split())
        print(f"error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.json:
        print(json.dumps(_json_report(args, result, names, note), allow_nan=False))
    else:
        print(_text_report(args, result, a, b, names, note))
    return int(result.verdict)
