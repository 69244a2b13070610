"""magswarm's EXR field maps as another implementation reads them: OpenEXR's own library (the
Academy Software Foundation's C++ code, through its `OpenEXR` Python bindings) decodes every
compression and deflate level that `magswarm field` writes to the very floats of the
uncompressed map, which this file parses byte by byte from the format's specification (not with
the exr crate that magswarm writes with). magswarm codes ZIP blocks itself
(src/output/exr_zip.rs), so this is the check that other readers take them.

The CLI binary is `MAGSWARM_BIN` (CI sets it: a missing binary is then a failure), else
target/debug or target/release of this checkout; without one, or without OpenEXR, the tests
skip loudly."""

import os
import pathlib
import struct
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def magswarm_bin():
    named = os.environ.get("MAGSWARM_BIN")
    if named:
        path = pathlib.Path(named)
        if not path.is_absolute():
            path = ROOT / path
        assert path.exists(), f"MAGSWARM_BIN={named} does not exist"
        return path
    for profile in ("debug", "release"):
        path = ROOT / "target" / profile / "magswarm"
        if path.exists():
            return path
    print("\nSKIPPED EXR READER TEST: no magswarm binary (cargo build, or set MAGSWARM_BIN)")
    pytest.skip("no magswarm binary")


def openexr():
    try:
        import OpenEXR
    except ImportError:
        print("\nSKIPPED EXR READER TEST: the OpenEXR bindings are not installed (pip install openexr)")
        pytest.skip("OpenEXR not installed")
    return OpenEXR


def field(tmp_path, name, *args):
    out = tmp_path / name
    cmd = [str(magswarm_bin()), "field", "--backend", "cpu", "--quantities", "b,jacobian",
           "--out", str(out), *args]
    run = subprocess.run(cmd, capture_output=True, text=True)
    assert run.returncode == 0, f"{cmd}: {run.stderr}"
    return out / "field.exr"


def read_uncompressed(path):
    """Every part of an uncompressed scan-line EXR (single- or multi-part), as
    [(name, {channel: float32 array (height, width)})], from the file format alone: magic and
    version, per part its attributes (name, type, size, value) up to a 0 byte, then per part
    its offset table, then chunks (a part number in multi-part files, the line y, the byte
    count, and the line's channels one after another, each `width` float32)."""
    b = path.read_bytes()
    assert b[:4] == bytes([0x76, 0x2F, 0x31, 0x01]), "not an EXR"
    (flags,) = struct.unpack_from("<I", b, 4)
    multipart = bool(flags & 0x1000)
    pos, headers = 8, []
    while True:
        attrs = {}
        while b[pos] != 0:
            end = b.index(b"\0", pos)
            name = b[pos:end].decode()
            pos = end + 1
            end = b.index(b"\0", pos)
            pos = end + 1
            (size,) = struct.unpack_from("<i", b, pos)
            pos += 4
            attrs[name] = b[pos:pos + size]
            pos += size
        pos += 1
        headers.append(attrs)
        if not multipart or b[pos] == 0:
            pos += 1 if multipart else 0
            break
    parts = []
    for attrs in headers:
        assert attrs["compression"][0] == 0, "uncompressed files only"
        channels, v, q = [], attrs["channels"], 0
        while v[q] != 0:
            end = v.index(b"\0", q)
            channels.append(v[q:end].decode())
            (pixel_type,) = struct.unpack_from("<i", v, end + 1)
            assert pixel_type == 2, "float32 channels"
            q = end + 1 + 16
        x0, y0, x1, y1 = struct.unpack("<4i", attrs["dataWindow"])
        name = attrs["name"].decode() if "name" in attrs else ""
        parts.append((name, channels, x1 - x0 + 1, y1 - y0 + 1, y0))
    offsets = []
    for _, _, _, h, _ in parts:
        offsets.append(struct.unpack_from(f"<{h}Q", b, pos))
        pos += 8 * h
    out = []
    for k, (name, channels, w, h, y0) in enumerate(parts):
        data = {c: np.zeros((h, w), np.float32) for c in channels}
        for o in offsets[k]:
            if multipart:
                (part,) = struct.unpack_from("<i", b, o)
                assert part == k
                o += 4
            y, n = struct.unpack_from("<2i", b, o)
            assert n == 4 * w * len(channels)
            line = np.frombuffer(b, np.float32, w * len(channels), o + 8).reshape(len(channels), w)
            for c, values in zip(channels, line):
                data[c][y - y0] = values
        out.append((name, data))
    return out


def read_openexr(path):
    """Every part as OpenEXR's library decodes it, and each part's compression."""
    f = openexr().File(str(path))
    return [
        (p.name(), {c: np.asarray(ch.pixels) for c, ch in p.channels.items()}, p.header["compression"])
        for p in f.parts
    ]


CASES = [
    ("rle", [], "RLE_COMPRESSION"),
    ("zips", [], "ZIPS_COMPRESSION"),
    ("zip", [], "ZIP_COMPRESSION"),
    ("zip", ["--exr-zip-level", "1"], "ZIP_COMPRESSION"),
    ("zip", ["--exr-zip-level", "4"], "ZIP_COMPRESSION"),
    ("zip", ["--exr-zip-level", "9"], "ZIP_COMPRESSION"),
    ("zips", ["--exr-zip-level", "9"], "ZIPS_COMPRESSION"),
    ("piz", [], "PIZ_COMPRESSION"),
]


def assert_same_parts(got, expect, what):
    assert [p[0] for p in got] == [p[0] for p in expect], what
    for (name, channels, _), (_, reference) in zip(got, expect):
        assert sorted(channels) == sorted(reference), f"{what}, part {name}"
        for c, values in reference.items():
            # Bit for bit (NaN-safe): the maps are lossless.
            assert np.array_equal(channels[c].view(np.uint32), values.view(np.uint32)), \
                f"{what}, part {name}, channel {c}"


@pytest.mark.parametrize("compression,extra,expect", CASES)
def test_openexr_reads_every_compression_of_a_plane_map(tmp_path, compression, extra, expect):
    openexr()
    plane = ["--resolution", "300x77"]
    reference = read_uncompressed(field(tmp_path, "none", *plane, "--exr-compression", "none"))
    assert reference[0][1]["Bmag"].max() > 1e-4, "a field, not zeros"
    # OpenEXR reads the uncompressed map as this parser does.
    assert_same_parts(read_openexr(tmp_path / "none" / "field.exr"), reference, "none")
    path = field(tmp_path, "c", *plane, "--exr-compression", compression, *extra)
    got = read_openexr(path)
    assert all(p[2].name == expect for p in got), [p[2] for p in got]
    assert_same_parts(got, reference, f"{compression} {extra}")


def test_openexr_reads_a_zip_box_map_part_by_part(tmp_path):
    openexr()
    box = ["--box", "-0.02,0.02,-0.01,0.01,0.03,0.07", "--resolution", "40x24x5"]
    reference = read_uncompressed(field(tmp_path, "none", *box, "--exr-compression", "none"))
    assert len(reference) == 5
    got = read_openexr(field(tmp_path, "zip", *box))
    assert_same_parts(got, reference, "zip box")
