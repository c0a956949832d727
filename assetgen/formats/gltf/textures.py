"""An avatar's WebP textures as PNG (``--textures png``), for consumers without a WebP decoder: Godot 3.2 fails to
import them (``ERR_FILE_CORRUPT``), and glTF 2.0's core image types are PNG and JPEG only.

Every image that is WebP (its ``mimeType``, a ``data:image/webp`` URI, or bytes that start as RIFF…WEBP) is decoded
with Pillow and stored as a lossless PNG of the same pixels (alpha kept). A texture whose ``EXT_texture_webp`` names
the image takes it as its own ``source`` (the fallback image it may have had is left in the file), and the extension
leaves ``extensionsUsed`` / ``extensionsRequired``.
"""
from __future__ import annotations

import base64
import io

from ...errors import OutputError

WEBP = "EXT_texture_webp"


def is_webp(data: bytes) -> bool:
    return data[:4] == b"RIFF" and data[8:12] == b"WEBP"


def png_of(data: bytes, label: str) -> bytes:
    """The PNG of a WebP image's pixels."""
    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as image:
            image.load()
            if image.mode not in ("RGB", "RGBA", "L", "LA"):
                image = image.convert("RGBA" if "A" in image.getbands() else "RGB")
            out = io.BytesIO()
            image.save(out, format="PNG", optimize=False)
            return out.getvalue()
    except Exception as error:  # Pillow raises several types for an undecodable image
        raise OutputError(f"{label}: a WebP texture cannot be decoded ({error}); export with --textures keep") from None


def png_textures(doc: dict, blob: bytes, label: str = "avatar") -> dict[int, bytes]:
    """Convert the document's WebP images to PNG in place (``doc``'s images and textures), returning {bufferView: the
    PNG bytes} for the images stored in views: the caller puts those bytes in place of the views' own
    (``decompress.decompressed``'s ``replaced``, or ``replace_views``). {} and ``doc`` untouched when no image is WebP."""
    views = doc.get("bufferViews", [])
    replaced: dict[int, bytes] = {}
    for image in doc.get("images", []):
        if "bufferView" in image:
            view = views[image["bufferView"]]
            if view.get("extensions"):  # a compressed view holds no image; nothing to read here
                continue
            start = view.get("byteOffset", 0)
            data = bytes(blob[start : start + view["byteLength"]])
            if image.get("mimeType") == "image/webp" or is_webp(data):
                replaced[image["bufferView"]] = png_of(data, label)
                image["mimeType"] = "image/png"
        elif str(image.get("uri", "")).startswith("data:"):
            head, _, body = image["uri"].partition(",")
            data = base64.b64decode(body)
            if "image/webp" in head or is_webp(data):
                image["uri"] = "data:image/png;base64," + base64.b64encode(png_of(data, label)).decode()
                image.pop("mimeType", None)
    for texture in doc.get("textures", []):
        ext = texture.get("extensions", {}).pop(WEBP, None)
        if ext is not None and "source" in ext:
            texture["source"] = ext["source"]
        if "extensions" in texture and not texture["extensions"]:
            texture.pop("extensions")
    for key in ("extensionsUsed", "extensionsRequired"):
        kept = [e for e in doc.get(key, []) if e != WEBP]
        if kept:
            doc[key] = kept
        else:
            doc.pop(key, None)
    return replaced


def replace_views(doc: dict, blob: bytearray, replaced: dict[int, bytes]) -> None:
    """Each view in ``replaced`` re-pointed at its new bytes, appended to ``blob`` (a document that keeps its
    compressed data: the old bytes stay, unreferenced)."""
    from . import container

    for index, data in sorted(replaced.items()):
        container.pad(blob, 16)
        view = doc["bufferViews"][index]
        view.update(buffer=0, byteOffset=len(blob), byteLength=len(data))
        blob.extend(data)
