"""
Binary PCD writer (PCL's ``.pcd`` v0.7, DATA binary) for POINT_DTYPE clouds (pure numpy).

Public API::

    write_pcd(path, points, viewpoint=None)   # fields x y z intensity ring return_type time
    read_pcd(path) -> np.ndarray              # the same fields back (for tests and tools)

PCL reads every field with its exact type (F4 / U2 / U1); the padding byte of POINT_DTYPE is
not written (PCD binary data is packed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_PCD_TYPES = {'f': 'F', 'u': 'U', 'i': 'I'}


def _packed(dtype: np.dtype) -> np.dtype:
    return np.dtype([(name, dtype.fields[name][0]) for name in dtype.names])


def write_pcd(path: str | Path, points: np.ndarray) -> None:
    """Write a structured point array as a binary PCD (unordered, height 1)."""
    packed = _packed(points.dtype)
    data = np.empty(points.shape[0], packed)
    for name in packed.names:
        data[name] = points[name]
    sizes = ' '.join(str(packed.fields[n][0].itemsize) for n in packed.names)
    types = ' '.join(_PCD_TYPES[packed.fields[n][0].kind] for n in packed.names)
    header = (
        '# .PCD v0.7 - Point Cloud Data file format\n'
        'VERSION 0.7\n'
        f'FIELDS {" ".join(packed.names)}\n'
        f'SIZE {sizes}\n'
        f'TYPE {types}\n'
        f'COUNT {" ".join("1" for _ in packed.names)}\n'
        f'WIDTH {data.size}\n'
        'HEIGHT 1\n'
        'VIEWPOINT 0 0 0 1 0 0 0\n'
        f'POINTS {data.size}\n'
        'DATA binary\n'
    )
    with open(path, 'wb') as fh:
        fh.write(header.encode('ascii'))
        fh.write(data.astype(packed.newbyteorder('<')).tobytes())


def read_pcd(path: str | Path) -> np.ndarray:
    """Read a binary PCD written by :func:`write_pcd` (or any packed binary PCD)."""
    raw = Path(path).read_bytes()
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.index(b'\n', pos)
        line = raw[pos:end].decode('ascii').strip()
        pos = end + 1
        if not line or line.startswith('#'):
            continue
        key, *vals = line.split()
        header[key] = vals
        if key == 'DATA':
            break
    if header['DATA'][0] != 'binary':
        msg = f'{path}: only binary PCD is supported, got DATA {header["DATA"][0]}'
        raise ValueError(msg)
    kinds = {'F': 'f', 'U': 'u', 'I': 'i'}
    dtype = np.dtype([(n, f'<{kinds[t]}{s}') for n, s, t in
                      zip(header['FIELDS'], header['SIZE'], header['TYPE'], strict=True)])
    n = int(header['POINTS'][0])
    return np.frombuffer(raw, dtype=dtype, count=n, offset=pos)
