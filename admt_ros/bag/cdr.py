"""Pure-Python CDR (XCDR1, little/big endian) decoder and encoder driven by ``ros2msg`` text.

No rclpy: the offline analyzer decodes bags with this. ``Codec(type_name, schema_text)``
parses the concatenated definition (as stored in the MCAP schema record, see msgdefs.py)
and provides ``decode(bytes) -> Msg`` and ``encode(obj) -> bytes``. Decoded messages are
``Msg`` objects with attribute access (``m.header.stamp.sec``) so the analysis code works
on them and on rclpy messages alike. Numeric sequences / arrays decode to numpy arrays.
"""
from __future__ import annotations

import re
import struct

import numpy as np

from .msgdefs import DELIM

_PRIM = {
    'bool': ('?', 1), 'byte': ('B', 1), 'char': ('B', 1), 'int8': ('b', 1), 'uint8': ('B', 1),
    'int16': ('h', 2), 'uint16': ('H', 2), 'int32': ('i', 4), 'uint32': ('I', 4),
    'int64': ('q', 8), 'uint64': ('Q', 8), 'float32': ('f', 4), 'float64': ('d', 8),
}
_NP = {'?': np.bool_, 'B': np.uint8, 'b': np.int8, 'h': np.int16, 'H': np.uint16,
       'i': np.int32, 'I': np.uint32, 'q': np.int64, 'Q': np.uint64, 'f': np.float32,
       'd': np.float64}
_ARRAY = re.compile(r'^(.*?)\[(<=)?(\d*)\]$')


class CdrError(ValueError):
    pass


class Msg:
    """Decoded message: attributes in field order; ``__slots__``-free for simplicity."""

    __slots__ = ('_type', '__dict__')

    def __init__(self, _type='', **fields):
        self._type = _type
        self.__dict__.update(fields)

    def __repr__(self):
        inner = ', '.join(f'{k}={v!r}' for k, v in self.__dict__.items())
        return f'{self._type}({inner})'

    def __eq__(self, other):
        if not isinstance(other, Msg):
            return NotImplemented
        a, b = self.__dict__, other.__dict__
        if a.keys() != b.keys():
            return False
        for k in a:
            x, y = a[k], b[k]
            if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
                if not np.array_equal(np.asarray(x), np.asarray(y)):
                    return False
            elif x != y:
                return False
        return True


def _short(name):
    parts = name.split('/')
    return f'{parts[0]}/{parts[-1]}' if len(parts) >= 2 else name


def parse_schema(type_name: str, text: str) -> dict:
    """{'pkg/Type': [(field, base_type, array_kind, length)]} for the root and dependencies.

    array_kind: None (scalar), 'fixed' (length N), 'seq' (unbounded or bounded).
    """
    sections = [('', text)]
    if DELIM in text:
        parts = text.split(DELIM)
        sections = [('', parts[0])]
        for p in parts[1:]:
            head, _, body = p.partition('\n')
            if not head.startswith('MSG: '):
                raise CdrError(f'schema section header {head!r} is not "MSG: pkg/Type"')
            sections.append((head[5:].strip(), body))
    types = {}
    root = _short(type_name)
    for name, body in sections:
        key = _short(name) if name else root
        pkg = key.split('/')[0]
        fields = []
        for raw in body.splitlines():
            line = raw.split('#', 1)[0].strip()
            if not line:
                continue
            toks = line.split(None, 1)
            if len(toks) < 2:
                raise CdrError(f'cannot parse definition line {raw!r} of {key}')
            ftype, rest = toks
            rest = rest.strip()
            fname = rest.split(None, 1)[0]
            if '=' in fname or (len(rest.split(None, 1)) > 1 and rest.split(None, 1)[1].startswith('=')):
                continue                                   # constant
            m = _ARRAY.match(ftype)
            kind, length = None, 0
            if m:
                ftype = m.group(1)
                if m.group(3) and not m.group(2):
                    kind, length = 'fixed', int(m.group(3))
                else:
                    kind = 'seq'
            if ftype.startswith('string<=') or ftype.startswith('wstring<='):
                ftype = ftype.split('<=')[0]
            if ftype not in _PRIM and ftype not in ('string', 'wstring'):
                ftype = ftype if '/' in ftype else f'{pkg}/{ftype}'
                ftype = _short(ftype)
            fields.append((fname, ftype, kind, length))
        types[key] = fields
    types['__root__'] = root
    return types


class Codec:
    def __init__(self, type_name: str, schema_text: str):
        self.type_name = type_name
        self.types = parse_schema(type_name, schema_text)
        self.root = self.types['__root__']
        self._fast = None
        for key, fields in self.types.items():
            if key == '__root__':
                continue
            for _, ft, _, _ in fields:
                if ft not in _PRIM and ft not in ('string', 'wstring') and ft not in self.types:
                    raise CdrError(f'schema of {type_name} lacks the definition of {ft}')

    # ------------------------------------------------------------------ decode
    def decode(self, data) -> Msg:
        buf = memoryview(data)
        if len(buf) < 4:
            raise CdrError(f'{self.type_name}: {len(buf)} bytes is shorter than the CDR header')
        rep = buf[1]
        if buf[0] != 0 or rep not in (0, 1):
            raise CdrError(f'{self.type_name}: unsupported CDR encapsulation {bytes(buf[:4]).hex()}')
        if rep == 1:
            fast = self._fast
            if fast is None:
                fast = self._fast = _compile_le(self.types, self.root)
            try:
                return fast(buf[4:], 0)[0]
            except (struct.error, IndexError, ValueError, CdrError):
                pass                    # the interpreter below names the problem
        self._e = '<' if rep == 1 else '>'
        self._b = buf[4:]
        try:
            msg, _ = self._dec(self.root, 0)
        except (struct.error, IndexError, ValueError) as exc:
            raise CdrError(f'{self.type_name}: truncated or malformed CDR payload ({exc})') from None
        return msg

    def _dec(self, tname, off):
        b, e = self._b, self._e
        out = {}
        for fname, ft, kind, length in self.types[tname]:
            if kind is None:
                val, off = self._dec_one(ft, off)
            else:
                if kind == 'seq':
                    off = (off + 3) & ~3
                    (n,) = struct.unpack_from(e + 'I', b, off)
                    off += 4
                else:
                    n = length
                if ft in _PRIM:
                    code, size = _PRIM[ft]
                    if n:
                        off = (off + size - 1) & ~(size - 1)
                    end = off + n * size
                    if end > len(b):
                        raise CdrError(f'array {fname} of {n} {ft} runs past the end')
                    val = np.frombuffer(b[off:end], dtype=np.dtype(_NP[code]).newbyteorder(e)).copy()
                    if e == '>':
                        val = val.astype(val.dtype.newbyteorder('='))
                    off = end
                else:
                    val = []
                    for _ in range(n):
                        v, off = self._dec_one(ft, off)
                        val.append(v)
            out[fname] = val
        return Msg(tname, **out), off

    def _dec_one(self, ft, off):
        b, e = self._b, self._e
        if ft in _PRIM:
            code, size = _PRIM[ft]
            off = (off + size - 1) & ~(size - 1)
            (v,) = struct.unpack_from(e + code, b, off)
            return v, off + size
        if ft == 'string':
            off = (off + 3) & ~3
            (n,) = struct.unpack_from(e + 'I', b, off)
            off += 4
            if off + n > len(b):
                raise CdrError('string runs past the end')
            s = bytes(b[off:off + max(n - 1, 0)]).decode('utf-8', 'replace')
            return s, off + n
        if ft == 'wstring':
            off = (off + 3) & ~3
            (n,) = struct.unpack_from(e + 'I', b, off)
            off += 4
            s = bytes(b[off:off + 2 * n]).decode('utf-16-le' if e == '<' else 'utf-16-be', 'replace')
            return s, off + 2 * n
        return self._dec(ft, off)

    # ------------------------------------------------------------------ encode
    def encode(self, obj) -> bytes:
        """Serialise ``obj`` (Msg, rclpy message, dict or anything with the attributes)."""
        self._out = bytearray()
        self._enc(self.root, obj)
        return b'\x00\x01\x00\x00' + bytes(self._out)

    def _pad(self, size):
        out = self._out
        r = len(out) % size
        if r:
            out.extend(b'\x00' * (size - r))

    def _get(self, obj, name):
        if isinstance(obj, dict):
            return obj.get(name)
        return getattr(obj, name, None)

    def _enc(self, tname, obj):
        out = self._out
        for fname, ft, kind, length in self.types[tname]:
            v = self._get(obj, fname)
            if kind is None:
                self._enc_one(ft, v)
                continue
            seq = [] if v is None else v
            n = len(seq)
            if kind == 'seq':
                self._pad(4)
                out.extend(struct.pack('<I', n))
            elif n != length:
                raise CdrError(f'{tname}.{fname}: fixed array needs {length} elements (got {n})')
            if ft in _PRIM:
                code, size = _PRIM[ft]
                if n:
                    self._pad(size)
                    out.extend(np.asarray(seq, dtype=np.dtype(_NP[code]).newbyteorder('<')).tobytes())
            else:
                for item in seq:
                    self._enc_one(ft, item)

    def _enc_one(self, ft, v):
        out = self._out
        if ft in _PRIM:
            code, size = _PRIM[ft]
            self._pad(size)
            if v is None:
                v = 0
            if code == '?':
                v = bool(v)
            elif code in 'fd':
                v = float(v)
            else:
                v = int(v)
            out.extend(struct.pack('<' + code, v))
        elif ft == 'string':
            s = ('' if v is None else str(v)).encode()
            self._pad(4)
            out.extend(struct.pack('<I', len(s) + 1))
            out.extend(s + b'\x00')
        elif ft == 'wstring':
            s = ('' if v is None else str(v)).encode('utf-16-le')
            self._pad(4)
            out.extend(struct.pack('<I', len(s) // 2))
            out.extend(s)
        else:
            self._enc(ft, v if v is not None else {})


def _new_msg(t, d):
    m = Msg.__new__(Msg)
    m._type = t
    m.__dict__.update(d)
    return m


def _compile_le(types: dict, root: str):
    """Generate straight-line little-endian decoders (one Python function per type).

    Same semantics as ``Codec._dec`` (the reference interpreter; tests compare both):
    alignment relative to the end of the encapsulation header, numeric arrays -> numpy.
    """
    env = {'np': np, '_new': _new_msg, 'CdrError': CdrError, '_len': len}
    structs = {}

    def st(code):
        name = f'_S_{code}'
        if name not in structs:
            structs[name] = struct.Struct('<' + code).unpack_from
            env[name] = structs[name]
        return name

    env['_U32'] = struct.Struct('<I').unpack_from
    names = {}
    for k in types:
        if k != '__root__':
            names[k] = 'dec_' + re.sub(r'\W', '_', k)
    src = []
    for k, fields in types.items():
        if k == '__root__':
            continue
        L = [f'def {names[k]}(b, o):', '    n_b = _len(b)', '    d = {}']
        for fname, ft, kind, length in fields:
            key = repr(fname)
            if kind is None:
                if ft in _PRIM:
                    code, size = _PRIM[ft]
                    if size > 1:
                        L.append(f'    o = (o + {size - 1}) & {-size}')
                    L.append(f'    d[{key}] = {st(code)}(b, o)[0]; o += {size}')
                elif ft == 'string':
                    L += ['    o = (o + 3) & -4', '    n = _U32(b, o)[0]; o += 4',
                          '    if o + n > n_b: raise CdrError("string past the end")',
                          f'    d[{key}] = bytes(b[o:o + n - 1]).decode("utf-8", "replace") if n else ""; o += n']
                elif ft == 'wstring':
                    L += ['    o = (o + 3) & -4', '    n = _U32(b, o)[0]; o += 4',
                          f'    d[{key}] = bytes(b[o:o + 2 * n]).decode("utf-16-le", "replace"); o += 2 * n']
                else:
                    L.append(f'    d[{key}], o = {names[ft]}(b, o)')
                continue
            if kind == 'seq':
                L += ['    o = (o + 3) & -4', '    c = _U32(b, o)[0]; o += 4']
            else:
                L.append(f'    c = {length}')
            if ft in _PRIM:
                code, size = _PRIM[ft]
                dt = f'_DT_{code}'
                env[dt] = np.dtype(_NP[code]).newbyteorder('<')
                if size > 1:
                    L.append(f'    if c: o = (o + {size - 1}) & {-size}')
                L += [f'    e = o + c * {size}',
                      '    if e > n_b: raise CdrError("array past the end")',
                      f'    d[{key}] = np.frombuffer(b, {dt}, c, o).copy() if c else np.empty(0, {dt})',
                      '    o = e']
            elif ft == 'string':
                L += ['    lst = []', '    for _ in range(c):', '        o = (o + 3) & -4',
                      '        n = _U32(b, o)[0]; o += 4',
                      '        if o + n > n_b: raise CdrError("string past the end")',
                      '        lst.append(bytes(b[o:o + n - 1]).decode("utf-8", "replace") if n else ""); o += n',
                      f'    d[{key}] = lst']
            elif ft == 'wstring':
                L += ['    lst = []', '    for _ in range(c):', '        o = (o + 3) & -4',
                      '        n = _U32(b, o)[0]; o += 4',
                      '        lst.append(bytes(b[o:o + 2 * n]).decode("utf-16-le", "replace")); o += 2 * n',
                      f'    d[{key}] = lst']
            else:
                L += ['    lst = []', '    for _ in range(c):', f'        v, o = {names[ft]}(b, o)',
                      '        lst.append(v)', f'    d[{key}] = lst']
        L.append(f'    return _new({k!r}, d), o')
        src.append('\n'.join(L))
    exec(compile('\n\n'.join(src), f'<cdr {root}>', 'exec'), env)   # noqa: S102 - generated from the schema
    return env[names[root]]


_CACHE: dict = {}


def codec_for(type_name: str, schema_text: str | None = None) -> Codec:
    """Cached codec; without ``schema_text`` the installed definitions are used."""
    key = (type_name, schema_text)
    c = _CACHE.get(key)
    if c is None:
        if schema_text is None:
            from .msgdefs import full_text
            schema_text = full_text(type_name)
        c = _CACHE[key] = Codec(type_name, schema_text)
    return c
