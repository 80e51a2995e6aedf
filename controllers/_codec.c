/* The codec's hot path in C (controllers/protocol.py's Codec): decode a message of this run and
 * session, encode one, from a sequence of values or straight from the bus, put a reply's values
 * into the bus (scatter), and the bridge's reply decoded, checked and put there in one call
 * (apply). The same bytes and values as the struct code it stands in for (tests/test_protocol.py
 * compares them); Codec uses the struct code when this is not built. Little-endian machines
 * only: the wire is little endian, and a double is copied as it is.
 *
 * Why: at 1 kHz a message is decoded or encoded on each side of every exchange, and each Python
 * operation right after a message wakes the process costs two to three times what it costs warm
 * (docs/performance.md, issue 19): fewer of them is what shortens the round trip. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <string.h>

#define PREFIX_BYTES 44 /* magic, version, kind, run id, session */
#define TAIL_BYTES 18   /* tick u64, time f64, count u16 */
#define HEADER_BYTES (PREFIX_BYTES + TAIL_BYTES)
#define MAX_MESSAGE_BYTES 30000 /* protocol.MAX_MESSAGE_BYTES */

static PyObject *struct_error; /* struct.error: what the struct code raises for a bad value */

/* The number of values of `data` (bytes), its tick and time, when it starts with `prefix` (bytes
 * of PREFIX_BYTES), its length is a header and whole values (at most MAX_MESSAGE_BYTES), its
 * count agrees with its length and its time is finite; else -1. */
static Py_ssize_t header(PyObject *prefix, PyObject *data, uint64_t *tick, double *time)
{
    const char *p = PyBytes_AS_STRING(data);
    Py_ssize_t n = PyBytes_GET_SIZE(data);
    uint16_t count;
    if (n < HEADER_BYTES || (n - HEADER_BYTES) % 8 || n > MAX_MESSAGE_BYTES ||
        memcmp(p, PyBytes_AS_STRING(prefix), PREFIX_BYTES) != 0)
        return -1;
    memcpy(tick, p + PREFIX_BYTES, 8);
    memcpy(time, p + PREFIX_BYTES + 8, 8);
    memcpy(&count, p + PREFIX_BYTES + 16, 2);
    if (count != (n - HEADER_BYTES) / 8 || !isfinite(*time))
        return -1;
    return count;
}

/* The message's (tick, time, values) as fast says, or None; `finite`: None too when a value is
 * not finite. */
static PyObject *decode(PyObject *const *args, Py_ssize_t nargs, int finite)
{
    if (nargs != 2 || !PyBytes_Check(args[0]) || PyBytes_GET_SIZE(args[0]) != PREFIX_BYTES || !PyBytes_Check(args[1])) {
        PyErr_SetString(PyExc_TypeError, "(prefix: bytes of 44, data: bytes)");
        return NULL;
    }
    const char *data = PyBytes_AS_STRING(args[1]);
    uint64_t tick;
    double time;
    Py_ssize_t values = header(args[0], args[1], &tick, &time);
    if (values < 0)
        Py_RETURN_NONE;
    for (Py_ssize_t i = 0; finite && i < values; i++) {
        double v;
        memcpy(&v, data + HEADER_BYTES + 8 * i, 8);
        if (!isfinite(v))
            Py_RETURN_NONE;
    }
    PyObject *tuple = PyTuple_New(values);
    if (tuple == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < values; i++) {
        double v;
        memcpy(&v, data + HEADER_BYTES + 8 * i, 8);
        PyObject *f = PyFloat_FromDouble(v);
        if (f == NULL) {
            Py_DECREF(tuple);
            return NULL;
        }
        PyTuple_SET_ITEM(tuple, i, f);
    }
    PyObject *t = PyLong_FromUnsignedLongLong(tick), *x = PyFloat_FromDouble(time);
    if (t == NULL || x == NULL) {
        Py_XDECREF(t);
        Py_XDECREF(x);
        Py_DECREF(tuple);
        return NULL;
    }
    PyObject *out = PyTuple_New(3);
    if (out == NULL) {
        Py_DECREF(t);
        Py_DECREF(x);
        Py_DECREF(tuple);
        return NULL;
    }
    PyTuple_SET_ITEM(out, 0, t);
    PyTuple_SET_ITEM(out, 1, x);
    PyTuple_SET_ITEM(out, 2, tuple);
    return out;
}

/* fast(prefix, data) -> (tick, time, values) or None, as Codec.fast in Python: None unless the
 * message starts with `prefix`, its length is a header and whole values (at most
 * MAX_MESSAGE_BYTES), its count agrees with its length and its time is finite. */
static PyObject *codec_fast(PyObject *Py_UNUSED(self), PyObject *const *args, Py_ssize_t nargs)
{
    return decode(args, nargs, 0);
}

/* fast_finite(prefix, data): fast, and None too when a value is not finite (Codec.fast_finite). */
static PyObject *codec_fast_finite(PyObject *Py_UNUSED(self), PyObject *const *args, Py_ssize_t nargs)
{
    return decode(args, nargs, 1);
}

/* The header (prefix, tick, time, count) of a message of `count` values into a new bytes object
 * whose values are left to the caller: NULL (an exception set) when tick, time or count do not
 * fit, as struct says (struct.error). */
static PyObject *new_message(PyObject *prefix, PyObject *tick_obj, PyObject *time_obj, Py_ssize_t count, char **values)
{
    if (!PyBytes_Check(prefix) || PyBytes_GET_SIZE(prefix) != PREFIX_BYTES) {
        PyErr_SetString(PyExc_TypeError, "prefix: bytes of 44");
        return NULL;
    }
    if (count > 0xFFFF) {
        PyErr_SetString(struct_error, "ushort format requires 0 <= number <= 65535");
        return NULL;
    }
    PyObject *index = PyNumber_Index(tick_obj); /* an int, or what has __index__ (numpy's), as struct takes */
    if (index == NULL) {
        PyErr_SetString(struct_error, "required argument is not an integer");
        return NULL;
    }
    uint64_t tick = PyLong_AsUnsignedLongLong(index);
    Py_DECREF(index);
    if (tick == (uint64_t)-1 && PyErr_Occurred()) {
        PyErr_SetString(struct_error, "argument out of range");
        return NULL;
    }
    double time = PyFloat_AsDouble(time_obj);
    if (time == -1.0 && PyErr_Occurred()) {
        PyErr_SetString(struct_error, "required argument is not a float");
        return NULL;
    }
    PyObject *out = PyBytes_FromStringAndSize(NULL, HEADER_BYTES + 8 * count);
    if (out == NULL)
        return NULL;
    char *p = PyBytes_AS_STRING(out);
    uint16_t c = (uint16_t)count;
    memcpy(p, PyBytes_AS_STRING(prefix), PREFIX_BYTES);
    memcpy(p + PREFIX_BYTES, &tick, 8);
    memcpy(p + PREFIX_BYTES + 8, &time, 8);
    memcpy(p + PREFIX_BYTES + 16, &c, 2);
    *values = p + HEADER_BYTES;
    return out;
}

/* The values of a sequence as a new tuple, as the struct code takes them: TypeError for what
 * has no len(), struct.error when iterating it gives another count. A tuple of its own, so a
 * list that a value's __float__ changes is not read while it changes. */
static PyObject *values_tuple(PyObject *values)
{
    Py_ssize_t n = PyObject_Size(values);
    if (n < 0)
        return NULL;
    PyObject *tuple = PySequence_Tuple(values);
    if (tuple != NULL && PyTuple_GET_SIZE(tuple) != n) {
        PyErr_Format(struct_error, "pack expected %zd items for packing (got %zd)", n, PyTuple_GET_SIZE(tuple));
        Py_CLEAR(tuple);
    }
    return tuple;
}

/* encode(prefix, tick, time, values) -> bytes, as Codec.encode: values a sequence of numbers
 * (struct.error for one that is not). */
static PyObject *codec_encode(PyObject *Py_UNUSED(self), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "encode(prefix, tick, time, values)");
        return NULL;
    }
    PyObject *tuple = values_tuple(args[3]);
    if (tuple == NULL)
        return NULL;
    Py_ssize_t count = PyTuple_GET_SIZE(tuple);
    char *values;
    PyObject *out = new_message(args[0], args[1], args[2], count, &values);
    for (Py_ssize_t i = 0; out != NULL && i < count; i++) {
        double v = PyFloat_AsDouble(PyTuple_GET_ITEM(tuple, i));
        if (v == -1.0 && PyErr_Occurred()) {
            PyErr_SetString(struct_error, "required argument is not a float");
            Py_CLEAR(out);
            break;
        }
        memcpy(values + 8 * i, &v, 8);
    }
    Py_DECREF(tuple);
    return out;
}

/* The bus `bus_obj` (a buffer of doubles; `flags`: PyBUF_WRITABLE too where it is written) held
 * in `bus`, and the indices `idx_obj` (a buffer of int64, maybe unaligned) copied into `*at`
 * (`*count` of them), each checked within the bus. Copied before any Python code runs (a value's
 * __float__ may change a bytearray's indices), so read from the copy after. 0, or -1 with an
 * exception set (ValueError for buffers of part items, IndexError for an index beyond the bus)
 * and nothing held; else release `bus` with PyBuffer_Release and free `*at` with PyMem_Free. */
static int bus_and_indices(PyObject *bus_obj, int flags, PyObject *idx_obj, Py_buffer *bus, int64_t **at,
                           Py_ssize_t *count)
{
    Py_buffer idx;
    if (PyObject_GetBuffer(bus_obj, bus, flags) < 0)
        return -1;
    if (PyObject_GetBuffer(idx_obj, &idx, PyBUF_C_CONTIGUOUS) < 0) {
        PyBuffer_Release(bus);
        return -1;
    }
    Py_ssize_t size = bus->len / 8;
    *count = idx.len / 8;
    *at = NULL;
    if (bus->len % 8 || idx.len % 8)
        PyErr_SetString(PyExc_ValueError, "a bus of float64 and indices of int64: whole 8-byte items");
    else if ((*at = PyMem_Malloc(*count ? 8 * *count : 8)) == NULL)
        PyErr_NoMemory();
    else
        memcpy(*at, idx.buf, 8 * *count);
    PyBuffer_Release(&idx);
    for (Py_ssize_t i = 0; *at != NULL && i < *count; i++) {
        if ((*at)[i] < 0 || (*at)[i] >= size) {
            PyErr_SetString(PyExc_IndexError, "an index beyond the bus");
            PyMem_Free(*at);
            *at = NULL;
        }
    }
    if (*at == NULL) {
        PyBuffer_Release(bus);
        return -1;
    }
    return 0;
}

/* encode_from(prefix, tick, time, bus, indices) -> bytes: the values bus[indices] (bus: a
 * buffer of doubles, indices: a buffer of int64 within it), as encode of them. */
static PyObject *codec_encode_from(PyObject *Py_UNUSED(self), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "encode_from(prefix, tick, time, bus, indices)");
        return NULL;
    }
    Py_buffer bus;
    int64_t *at;
    Py_ssize_t count;
    if (bus_and_indices(args[3], PyBUF_C_CONTIGUOUS, args[4], &bus, &at, &count) < 0)
        return NULL;
    char *values;
    PyObject *out = new_message(args[0], args[1], args[2], count, &values);
    for (Py_ssize_t i = 0; out != NULL && i < count; i++)
        memcpy(values + 8 * i, (const char *)bus.buf + 8 * at[i], 8);
    PyMem_Free(at);
    PyBuffer_Release(&bus);
    return out;
}

/* scatter(bus, indices, values): bus[indices] = values (bus: a writable buffer of doubles,
 * indices: int64 within it, values: a sequence of as many numbers); nothing written on an error. */
static PyObject *codec_scatter(PyObject *Py_UNUSED(self), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "scatter(bus, indices, values)");
        return NULL;
    }
    Py_buffer bus;
    int64_t *at;
    Py_ssize_t count;
    if (bus_and_indices(args[0], PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE, args[1], &bus, &at, &count) < 0)
        return NULL;
    PyObject *out = NULL, *tuple = values_tuple(args[2]);
    double *converted = NULL;
    if (tuple == NULL)
        goto done;
    if (PyTuple_GET_SIZE(tuple) != count) {
        PyErr_SetString(PyExc_ValueError, "as many values as indices");
        goto done;
    }
    converted = PyMem_Malloc(count ? 8 * count : 8);
    if (converted == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t i = 0; i < count; i++) { /* every value converted before one is written */
        converted[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(tuple, i));
        if (converted[i] == -1.0 && PyErr_Occurred())
            goto done;
    }
    for (Py_ssize_t i = 0; i < count; i++)
        memcpy((char *)bus.buf + 8 * at[i], &converted[i], 8);
    out = Py_NewRef(Py_None);
done:
    PyMem_Free(converted);
    PyMem_Free(at);
    Py_XDECREF(tuple);
    PyBuffer_Release(&bus);
    return out;
}

/* apply(prefix, data, tick, bounds, bus, indices) -> bool: True when `data` is a reply of
 * this run and session (as fast takes it) for `tick`, with one value per index, each within its
 * [lo, hi] (`bounds`: bytes of lo, hi doubles per value; a NaN is in no range): its values are
 * written to bus[indices] then. False, nothing written, for anything else: the caller's Python
 * path says what is wrong with it. The bridge's lockstep reply in one call (decode, checks,
 * scatter), with no Python object made for its values. */
static PyObject *codec_apply(PyObject *Py_UNUSED(self), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 6 || !PyBytes_Check(args[0]) || PyBytes_GET_SIZE(args[0]) != PREFIX_BYTES ||
        !PyBytes_Check(args[1]) || !PyBytes_Check(args[3]) || !PyBytes_Check(args[5])) {
        PyErr_SetString(PyExc_TypeError, "apply(prefix: bytes of 44, data: bytes, tick: int, bounds: bytes, bus, "
                                         "indices: bytes)");
        return NULL;
    }
    const char *data = PyBytes_AS_STRING(args[1]);
    Py_ssize_t count = PyBytes_GET_SIZE(args[5]) / 8;
    if (PyBytes_GET_SIZE(args[5]) % 8 || PyBytes_GET_SIZE(args[3]) != 16 * count) {
        PyErr_SetString(PyExc_ValueError, "indices of int64 and bounds of two float64 per index");
        return NULL;
    }
    PyObject *index = PyNumber_Index(args[2]); /* an int, or what stands for one (numpy's) */
    if (index == NULL)
        return NULL;
    uint64_t want = PyLong_AsUnsignedLongLong(index);
    Py_DECREF(index);
    if (want == (uint64_t)-1 && PyErr_Occurred()) { /* no message has a negative tick, or one of 2**64 */
        if (!PyErr_ExceptionMatches(PyExc_OverflowError))
            return NULL;
        PyErr_Clear();
        Py_RETURN_FALSE;
    }
    uint64_t tick;
    double time;
    if (header(args[0], args[1], &tick, &time) != count || tick != want)
        Py_RETURN_FALSE;
    const char *bounds = PyBytes_AS_STRING(args[3]);
    for (Py_ssize_t i = 0; i < count; i++) {
        double v, lo, hi;
        memcpy(&v, data + HEADER_BYTES + 8 * i, 8);
        memcpy(&lo, bounds + 16 * i, 8);
        memcpy(&hi, bounds + 16 * i + 8, 8);
        if (!(lo <= v && v <= hi))
            Py_RETURN_FALSE;
    }
    Py_buffer bus;
    int64_t *at; /* every index checked before one value is written */
    if (bus_and_indices(args[4], PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE, args[5], &bus, &at, &count) < 0)
        return NULL;
    for (Py_ssize_t i = 0; i < count; i++)
        memcpy((char *)bus.buf + 8 * at[i], data + HEADER_BYTES + 8 * i, 8);
    PyMem_Free(at);
    PyBuffer_Release(&bus);
    Py_RETURN_TRUE;
}

static PyMethodDef methods[] = {
    {"fast", (PyCFunction)(void (*)(void))codec_fast, METH_FASTCALL, "(tick, time, values) or None"},
    {"fast_finite", (PyCFunction)(void (*)(void))codec_fast_finite, METH_FASTCALL, "fast, all values finite"},
    {"encode", (PyCFunction)(void (*)(void))codec_encode, METH_FASTCALL, "a message of values"},
    {"scatter", (PyCFunction)(void (*)(void))codec_scatter, METH_FASTCALL, "bus[indices] = values"},
    {"encode_from", (PyCFunction)(void (*)(void))codec_encode_from, METH_FASTCALL, "a message of bus values"},
    {"apply", (PyCFunction)(void (*)(void))codec_apply, METH_FASTCALL, "a valid reply's values into the bus"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_codec", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__codec(void)
{
#if PY_BIG_ENDIAN
    PyErr_SetString(PyExc_ImportError, "the C codec copies little-endian doubles: not on this machine");
    return NULL;
#else
    PyObject *st = PyImport_ImportModule("struct");
    if (st == NULL)
        return NULL;
    struct_error = PyObject_GetAttrString(st, "error");
    Py_DECREF(st);
    if (struct_error == NULL)
        return NULL;
    return PyModule_Create(&module);
#endif
}
