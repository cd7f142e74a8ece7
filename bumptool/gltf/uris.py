"""glTF buffer and image URIs: data: URIs decoded, file URIs kept inside the asset folder.

A relative URI is percent-decoded (RFC 3986, as glTF 2.0 §3.5 asks) and
resolved against the folder of the .gltf. The result, with every symlink
followed, must lie inside that folder: an absolute path, a ``..`` that
climbs out, or a symlink that points out is refused unless
``allow_outside`` (``--allow-outside``). URIs with a scheme other than
``data:`` (http:, file:, ...) are never fetched.
"""

from __future__ import annotations

import base64
import binascii
import os
import re
from pathlib import Path
from urllib.parse import quote, unquote_to_bytes

from bumptool.errors import BumptoolError

_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")
_DRIVE = re.compile(r"^[A-Za-z]:[\\/]")


def is_data_uri(uri: str) -> bool:
    """True for a ``data:`` URI."""
    return uri[:5].lower() == "data:"


def decode_data_uri(uri: str, what: str) -> tuple[bytes, str]:
    """(bytes, media type) of a ``data:[<mediatype>][;base64],<data>`` URI; BumptoolError naming ``what``."""
    head, sep, payload = uri[5:].partition(",")
    if not sep:
        raise BumptoolError(f"{what} data: URI has no ',' before its data")
    params = head.split(";")
    media = params[0].strip() or "text/plain"
    if any(p.strip().lower() == "base64" for p in params[1:]):
        try:
            data = base64.b64decode(unquote_to_bytes(payload), validate=True)
        except (binascii.Error, ValueError):
            raise BumptoolError(f"{what} data: URI is not valid base64") from None
    else:
        data = unquote_to_bytes(payload)
    return data, media


def encode_uri_path(relative: str) -> str:
    """A relative file name as a URI reference (percent-encoded, '/' kept)."""
    return quote(relative, safe="/")


def resolve_file_uri(uri: str, base: Path, what: str, *, allow_outside: bool = False) -> Path:
    """The file a relative ``uri`` names, from the asset folder ``base``.

    Raises BumptoolError (``"<what> uri '<uri>' points outside the asset
    folder"``) for absolute paths, ``..`` out of ``base`` and symlinks out of
    it, unless ``allow_outside``; also for non-data schemes and missing files.
    """
    shown = uri if len(uri) <= 120 else uri[:117] + "..."
    if _SCHEME.match(uri) and not _DRIVE.match(uri):
        raise BumptoolError(f"{what} uri '{shown}' is not a relative file path (only data: URIs and "
                            "relative paths are read)")
    try:
        rel = unquote_to_bytes(uri.split("#", 1)[0].split("?", 1)[0]).decode("utf-8")
    except UnicodeDecodeError:
        raise BumptoolError(f"{what} uri '{shown}' is not valid UTF-8 after percent-decoding") from None
    if not rel or "\x00" in rel:
        raise BumptoolError(f"{what} uri '{shown}' is empty or holds a NUL byte")
    base = Path(base)
    base_real = Path(os.path.realpath(base))
    absolute = rel.startswith(("/", "\\")) or bool(_DRIVE.match(rel))
    target = Path(rel) if absolute else base / rel
    real = Path(os.path.realpath(target))
    inside = not absolute and (real == base_real or base_real in real.parents)
    if not inside and not allow_outside:
        raise BumptoolError(f"{what} uri '{shown}' points outside the asset folder")
    if not real.exists():
        raise BumptoolError(f"{what} uri '{shown}': no such file")
    if real.is_dir():
        raise BumptoolError(f"{what} uri '{shown}' is a folder, not a file")
    return real


def read_uri(uri: str, base: Path, what: str, *, allow_outside: bool = False) -> bytes:
    """The bytes behind a buffer/image ``uri`` (data: URI or a file inside ``base``)."""
    if is_data_uri(uri):
        return decode_data_uri(uri, what)[0]
    path = resolve_file_uri(uri, base, what, allow_outside=allow_outside)
    try:
        return path.read_bytes()
    except OSError as e:
        raise BumptoolError(f"{what} uri '{uri}' cannot be read: {e.strerror or e}") from None
