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
_IDENT = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')
_TYPE_NAME = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*/[A-Za-z_][A-Za-z0-9_]*$')
MAX_DEPTH = 64
MAX_INLINE = 20_000                 # fields of one type with its nested messages inlined


def element_budget() -> int:
    """Most sequence/array elements of message or string type one message may decode to
    (each becomes a Python object): the bag memory cap over 256 bytes per object."""
    from .mcapio import memory_cap
    return memory_cap() // 256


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
                if not _TYPE_NAME.match(ftype):
                    raise CdrError(f'{key}.{fname}: type name {ftype!r} is not of the form pkg/Type')
            if not _IDENT.match(fname):
                raise CdrError(f'{key}: field name {fname!r} is not an identifier')
            fields.append((fname, ftype, kind, length))
        if not _TYPE_NAME.match(key):
            raise CdrError(f'type name {key!r} is not of the form pkg/Type')
        types[key] = fields
    types['__root__'] = root
    return types


def _check_graph(types: dict, type_name: str):
    """Refuse recursive schemas (a type that contains itself) and missing definitions;
    returns the minimum serialised size of each type (bytes, alignment ignored)."""
    minsize, state, inline = {}, {}, {}

    def visit(t, path):
        if state.get(t) == 'done':
            return minsize[t]
        if state.get(t) == 'open':
            cyc = ' -> '.join(path[path.index(t):] + [t])
            raise CdrError(f'schema of {type_name} is recursive ({cyc})')
        if len(path) > MAX_DEPTH:
            raise CdrError(f'schema of {type_name} nests deeper than {MAX_DEPTH} types')
        state[t] = 'open'
        total = fields = 0
        for _, ft, kind, length in types[t]:
            fields += 1
            if ft in _PRIM:
                one = _PRIM[ft][1]
            elif ft in ('string', 'wstring'):
                one = 4
            elif ft in types and ft != '__root__':
                one = visit(ft, path + [t])
                if kind is None:
                    fields += inline[ft]             # a nested message is inlined
            else:
                raise CdrError(f'schema of {type_name} lacks the definition of {ft}')
            total += 4 if kind == 'seq' else one * (length if kind == 'fixed' else 1)
            if fields > MAX_INLINE:
                raise CdrError(f'schema of {type_name}: {t} expands to more than {MAX_INLINE} fields '
                               '(nested types that each hold several of the next: fan-out)')
        state[t] = 'done'
        minsize[t] = total
        inline[t] = fields
        return total

    for t in types:
        if t != '__root__':
            visit(t, [])
    return minsize


class Codec:
    """Decoder/encoder of one message type. ``decode`` is bounded by the payload: every
    sequence count is checked against the bytes that remain (with the element type's
    minimum size), and one message decodes to at most ``element_budget()`` elements of
    message or string type; a schema that contains itself or names a non-identifier
    field/type is refused with a one-line CdrError when the codec is built."""

    def __init__(self, type_name: str, schema_text: str):
        self.type_name = type_name
        self.types = parse_schema(type_name, schema_text)
        self.root = self.types['__root__']
        self.minsize = _check_graph(self.types, type_name)
        self._fast = None
        self._dec_fn = None
        self._budget = [0]

    # ------------------------------------------------------------------ decode
    def decoder(self):
        """A function bytes -> Msg (the fastest path for little-endian payloads)."""
        if self._dec_fn is not None:
            return self._dec_fn
        if self._fast is None:
            self._fast = _compile_le(self.types, self.root, self.minsize, self._budget)
        fast, budget, limit, name, slow = self._fast, self._budget, element_budget(), self.type_name, self.decode

        def dec(data):
            if type(data) is not bytes:
                data = bytes(data)
            if data[:2] != b'\x00\x01' or len(data) < 4:
                return slow(data)
            budget[0] = limit
            try:
                return fast(data, 4)[0]
            except CdrError as exc:
                raise CdrError(f'{name}: {exc}') from None
            except (struct.error, IndexError, ValueError, TypeError) as exc:
                raise CdrError(f'{name}: truncated or malformed CDR payload ({exc})') from None
        self._dec_fn = dec
        return dec

    def decode(self, data) -> Msg:
        buf = memoryview(data)
        if len(buf) < 4:
            raise CdrError(f'{self.type_name}: {len(buf)} bytes is shorter than the CDR header')
        rep = buf[1]
        if buf[0] != 0 or rep not in (0, 1):
            raise CdrError(f'{self.type_name}: unsupported CDR encapsulation {bytes(buf[:4]).hex()}')
        if rep == 1:
            return self.decoder()(bytes(buf))
        return self.interpret(buf)

    def interpret(self, data) -> Msg:
        """The reference interpreter (either byte order; tests compare it with ``decoder``)."""
        buf = memoryview(data)
        if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
            raise CdrError(f'{self.type_name}: not a CDR payload')
        self._e = '<' if buf[1] == 1 else '>'
        self._b = buf[4:]
        self._budget[0] = element_budget()
        try:
            msg, _ = self._dec(self.root, 0)
        except (struct.error, IndexError, ValueError) as exc:
            raise CdrError(f'{self.type_name}: truncated or malformed CDR payload ({exc})') from None
        return msg

    def _count(self, ft, n, off, fname):
        """Bound a sequence/array of ``n`` ``ft`` elements by the remaining bytes and budget."""
        one = _PRIM[ft][1] if ft in _PRIM else (4 if ft in ('string', 'wstring') else self.minsize[ft])
        if n * max(one, 1) > len(self._b) - off:
            raise CdrError(f'{fname}: {n} elements of {ft} cannot fit the {len(self._b) - off} bytes left')
        if ft not in _PRIM:
            self._budget[0] -= n
            if self._budget[0] < 0:
                raise CdrError(f'{fname}: more elements than the decoder budget of {element_budget()} '
                               'per message (ADMT_BAG_MEMORY_CAP_MB raises it)')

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
                self._count(ft, n, off, fname)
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
        return _new_msg(tname, out), off   # not Msg(**out): a field may be named `self`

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
            if off + 2 * n > len(b):
                raise CdrError('wstring runs past the end')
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
    m = _msg_new(Msg)
    m._type = t
    m.__dict__ = d
    return m


_msg_new = object.__new__


class _Fn:
    """State while generating one function: lines, the pending run of primitive fields
    (one struct format with pad bytes), the static alignment knowledge ``o - 4 ≡ k mod A``
    and the message constructions waiting for the run to be unpacked."""

    def __init__(self):
        self.L, self.run, self.fmt, self.deferred = [], [], '', []
        self.A, self.k = 1, 0


class _Gen:
    """Code generator for one little-endian decoder (see ``_compile_le``).

    The offset ``o`` indexes the whole payload; CDR alignment is relative to byte 4 (after
    the encapsulation header). What is known statically about the alignment turns runs of
    primitive fields (across nested messages, which are inlined) into one
    ``struct.unpack_from`` with explicit pad bytes.
    """

    def __init__(self, types, minsize, env):
        self.types, self.minsize, self.env = types, minsize, env
        self.nvar = 0
        self.structs: dict = {}
        self.fns: dict = {}
        self.f: _Fn | None = None

    def var(self):
        self.nvar += 1
        return f'v{self.nvar}'

    def struct_fn(self, fmt):
        name = self.structs.get(fmt)
        if name is None:
            name = self.structs[fmt] = f'_S{len(self.structs)}'
            self.env[name] = struct.Struct('<' + fmt).unpack_from
        return name

    # ---- primitives of the current function
    def emit(self, line):
        self.f.L.append('    ' + line)

    def flush(self):
        f = self.f
        if f.run:
            names = ', '.join(f.run)
            self.emit(f'{names}, = {self.struct_fn(f.fmt)}(b, o); o += {struct.calcsize("<" + f.fmt)}')
        elif f.fmt:
            self.emit(f'o += {struct.calcsize("<" + f.fmt)}')
        f.run, f.fmt = [], ''
        for line in f.deferred:
            self.emit(line)
        f.deferred = []

    def align(self, size):
        f = self.f
        if size == 1:
            return
        if f.A >= size:
            p = (-f.k) % size
            f.fmt += 'x' * p
            f.k = (f.k + p) % f.A
        else:
            self.flush()
            self.emit('o = ((o + 3) & -8) + 4' if size == 8 else f'o = (o + {size - 1}) & {-size}')
            f.A, f.k = size, 0

    def advance(self, n):
        self.f.k = (self.f.k + n) % self.f.A

    def count_check(self, c, ft, fname):
        one = 4 if ft in ('string', 'wstring') else self.minsize[ft]
        self.emit(f'if {c} * {max(one, 1)} > n_b - o: raise CdrError("{fname}: " + str({c}) + '
                  f'" elements of {ft} cannot fit the " + str(n_b - o) + " bytes left")')
        self.emit(f'_bud[0] -= {c}')
        self.emit(f'if _bud[0] < 0: raise CdrError("{fname}: more elements than the decoder budget '
                  'per message (ADMT_BAG_MEMORY_CAP_MB raises it)")')

    # ---- one message type, inline into the current function
    def body(self, tname, target):
        f = self.f
        fields = []
        for fname, ft, kind, length in self.types[tname]:
            v = self.var()
            fields.append((fname, v))
            if kind is None and ft in _PRIM:
                code, size = _PRIM[ft]
                self.align(size)
                f.fmt += code
                f.run.append(v)
                self.advance(size)
                continue
            if kind is None and ft in ('string', 'wstring'):
                self.align(4)
                self.flush()
                self.emit('n = _U32(b, o)[0]; o += 4')
                if ft == 'string':
                    self.emit(f'if o + n > n_b: raise CdrError("{fname}: string runs past the end")')
                    self.emit(f'{v} = b[o:o + n - 1].decode("utf-8", "replace") if n else ""; o += n')
                else:
                    self.emit(f'if o + 2 * n > n_b: raise CdrError("{fname}: wstring runs past the end")')
                    self.emit(f'{v} = b[o:o + 2 * n].decode("utf-16-le", "replace"); o += 2 * n')
                f.A, f.k = 1, 0
                continue
            if kind is None:                        # nested message: inlined
                self.body(ft, v)
                continue
            if kind == 'seq':
                self.align(4)
                self.flush()
                self.emit('c = _U32(b, o)[0]; o += 4')
                c = 'c'
                self.advance(4)
            else:
                c = str(length)
            if ft in _PRIM:
                code, size = _PRIM[ft]
                dt = f'_DT_{code}' if code != '?' else '_DT_bool'
                self.env[dt] = np.dtype(_NP[code]).newbyteorder('<')
                if kind == 'fixed':
                    if length:
                        self.align(size)
                    self.flush()
                    self.emit(f'e = o + {length * size}')
                    self.emit(f'if e > n_b: raise CdrError("{fname}: array runs past the end")')
                    self.emit(f'{v} = np.frombuffer(b, {dt}, {length}, o).copy()' if length
                              else f'{v} = np.empty(0, {dt})')
                    self.emit('o = e')
                    self.advance(length * size)
                else:
                    if size > 1:
                        al = '((o + 3) & -8) + 4' if size == 8 else f'(o + {size - 1}) & {-size}'
                        self.emit(f'if c: o = {al}')
                    self.emit(f'e = o + c * {size}')
                    self.emit(f'if e > n_b: raise CdrError("{fname}: array runs past the end")')
                    self.emit(f'{v} = np.frombuffer(b, {dt}, c, o).copy() if c else np.empty(0, {dt})')
                    self.emit('o = e')
                    # from the 4-aligned count: elements of size <= 4 keep that size's
                    # alignment, 8-byte ones leave it 4-aligned whether c is 0 or not
                    f.A, f.k = min(size, 4), 0
                continue
            self.flush()
            self.count_check(c, ft, fname)
            if ft == 'string':
                self.emit(f'{v} = []')
                self.emit(f'for _ in range({c}):')
                self.emit('    o = (o + 3) & -4')
                self.emit('    n = _U32(b, o)[0]; o += 4')
                self.emit(f'    if o + n > n_b: raise CdrError("{fname}: string runs past the end")')
                self.emit(f'    {v}.append(b[o:o + n - 1].decode("utf-8", "replace") if n else ""); o += n')
            elif ft == 'wstring':
                self.emit(f'{v} = []')
                self.emit(f'for _ in range({c}):')
                self.emit('    o = (o + 3) & -4')
                self.emit('    n = _U32(b, o)[0]; o += 4')
                self.emit(f'    if o + 2 * n > n_b: raise CdrError("{fname}: wstring runs past the end")')
                self.emit(f'    {v}.append(b[o:o + 2 * n].decode("utf-16-le", "replace")); o += 2 * n')
            else:
                fn = self.function(ft)
                self.emit(f'{v} = []')
                self.emit(f'for _ in range({c}):')
                self.emit(f'    x, o = {fn}(b, o, n_b)')
                self.emit(f'    {v}.append(x)')
            f.A, f.k = 1, 0
        d = ', '.join(f'{n!r}: {v}' for n, v in fields)
        line = f'{target} = _new({tname!r}, {{{d}}})'
        if f.run or f.fmt:
            f.deferred.append(line)          # after the pending run is unpacked
        else:
            self.emit(line)

    def function(self, tname):
        """Name of a generated function ``(b, o, n_b) -> (Msg, o)`` decoding ``tname``."""
        name = self.fns.get(tname)
        if name is not None:
            return name
        name = self.fns[tname] = f'dec{len(self.fns)}'
        outer, self.f = self.f, _Fn()
        try:
            self.body(tname, 'r')
            self.flush()
            src = '\n'.join([f'def {name}(b, o, n_b):'] + self.f.L + ['    return r, o'])
        finally:
            self.f = outer
        exec(compile(src, f'<cdr {tname}>', 'exec'), self.env)   # noqa: S102 - from the checked schema
        return name


def _compile_le(types: dict, root: str, minsize: dict, budget: list):
    """Generate a little-endian decoder ``(payload bytes, 4) -> (Msg, end offset)``.

    Same semantics as ``Codec._dec`` (the reference interpreter; tests compare both on every
    type the package publishes): alignment relative to the end of the encapsulation header,
    numeric arrays -> numpy, bounded like the interpreter (counts vs remaining bytes, the
    per-message element budget in ``budget[0]``). Schemas are checked (identifiers, no
    recursion) before this runs, so the generated source only holds names it made itself.
    """
    env = {'np': np, '_new': _new_msg, 'CdrError': CdrError, '_U32': struct.Struct('<I').unpack_from,
           '_bud': budget, '_len': len}
    gen = _Gen(types, minsize, env)
    inner = env[gen.function(root)]

    def top(b, o):
        return inner(b, o, len(b))
    return top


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
