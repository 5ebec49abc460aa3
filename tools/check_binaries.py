"""Check that a built core module (or the one inside a wheel) is what its platform loads: the binary
format, the architecture, PyInit__core exported, and nothing imported beyond Python's stable ABI
and the system's own libraries.  Self-contained parsers of ELF, PE and Mach-O (no binutils for
foreign formats needed).

    python tools/check_binaries.py dist/wheels/*.whl      (the platform is read from the wheel's tag)
"""
import re
import struct
import sys
import tempfile
import zipfile
from pathlib import Path

# platform -> (format, machine)
EXPECT = {
    "linux-x64": ("elf", 62), "linux-arm64": ("elf", 183),
    "windows-x64": ("pe", 0x8664),
    "macos-x64": ("macho", 0x01000007), "macos-arm64": ("macho", 0x0100000C),
}
TAGS = {"manylinux_2_28_x86_64": "linux-x64", "manylinux_2_28_aarch64": "linux-arm64", "win_amd64": "windows-x64",
        "macosx_11_0_x86_64": "macos-x64", "macosx_11_0_arm64": "macos-arm64"}
ELF_LIBS = re.compile(r"^(libc\.so\.6|libm\.so\.6|libpthread\.so\.0|ld-linux.*)$")
PE_LIBS = re.compile(r"^(python3\.dll|kernel32\.dll|api-ms-win-crt-[a-z0-9-]+\.dll|ucrtbase\.dll|msvcrt\.dll)$", re.I)
MACHO_LIBS = re.compile(r"^/usr/lib/libSystem\.B\.dylib$")
GLIBC_MAX = (2, 28)


class BadBinary(RuntimeError):
    pass


def cstr(data, off):
    return data[off:data.index(b"\0", off)].decode()


def elf_info(d):
    if d[:4] != b"\x7fELF" or d[4] != 2 or d[5] != 1:
        raise BadBinary("not a 64-bit little-endian ELF file")
    e_type, machine = struct.unpack_from("<HH", d, 16)
    shoff, = struct.unpack_from("<Q", d, 40)
    shentsize, shnum = struct.unpack_from("<HH", d, 58)
    secs = [struct.unpack_from("<IIQQQQIIQQ", d, shoff + i * shentsize) for i in range(shnum)]
    exports, needed, versions = set(), [], set()
    for name, typ, flags, addr, off, size, link, info, align, entsize in secs:
        if typ == 11:  # SHT_DYNSYM
            stroff = secs[link][4]
            for k in range(size // 24):
                st_name, st_info, st_other, st_shndx, st_value, st_size = struct.unpack_from("<IBBHQQ", d, off + 24 * k)
                if st_shndx != 0 and st_info >> 4 in (1, 2) and st_info & 0xF == 2:
                    exports.add(cstr(d, stroff + st_name))
        elif typ == 6:  # SHT_DYNAMIC
            stroff = secs[link][4]
            for k in range(size // 16):
                tag, val = struct.unpack_from("<qQ", d, off + 16 * k)
                if tag == 1:
                    needed.append(cstr(d, stroff + val))
        elif typ == 0x6FFFFFFE:  # SHT_GNU_verneed
            stroff = secs[link][4]
            p = off
            while True:
                vn_version, vn_cnt, vn_file, vn_aux, vn_next = struct.unpack_from("<HHIII", d, p)
                a = p + vn_aux
                for _ in range(vn_cnt):
                    vna_hash, vna_flags, vna_other, vna_name, vna_next = struct.unpack_from("<IHHII", d, a)
                    versions.add(cstr(d, stroff + vna_name))
                    a += vna_next
                if not vn_next:
                    break
                p += vn_next
    return dict(format="elf", machine=machine, shared=e_type == 3, exports=exports, imports=needed, versions=versions)


def pe_info(d):
    if d[:2] != b"MZ":
        raise BadBinary("not a PE file (no MZ header)")
    pe, = struct.unpack_from("<I", d, 0x3C)
    if d[pe:pe + 4] != b"PE\0\0":
        raise BadBinary("not a PE file (no PE signature)")
    machine, nsec, _, _, _, optsize, chars = struct.unpack_from("<HHIIIHH", d, pe + 4)
    opt = pe + 24
    if struct.unpack_from("<H", d, opt)[0] != 0x20B:
        raise BadBinary("not PE32+ (64-bit)")
    ndirs, = struct.unpack_from("<I", d, opt + 108)
    dirs = [struct.unpack_from("<II", d, opt + 112 + 8 * i) for i in range(ndirs)]
    secs = [struct.unpack_from("<8sIIII", d, opt + optsize + 40 * i) for i in range(nsec)]

    def off(rva):
        for _, vsize, va, rawsize, raw in secs:
            if va <= rva < va + max(vsize, rawsize):
                return raw + rva - va
        raise BadBinary(f"RVA {rva:#x} outside every section")

    exports, imports = set(), []
    erva, esize = dirs[0]
    if erva:
        e = off(erva)
        nnames, = struct.unpack_from("<I", d, e + 24)
        names_rva, = struct.unpack_from("<I", d, e + 32)
        for k in range(nnames):
            exports.add(cstr(d, off(struct.unpack_from("<I", d, off(names_rva) + 4 * k)[0])))
    irva, isize = dirs[1]
    if irva:
        p = off(irva)
        while True:
            ilt, _, _, name_rva, iat = struct.unpack_from("<IIIII", d, p)
            if not name_rva:
                break
            imports.append(cstr(d, off(name_rva)))
            p += 20
    return dict(format="pe", machine=machine, shared=bool(chars & 0x2000), exports=exports, imports=imports,
                versions=set())


def macho_info(d):
    magic, cputype, _, filetype, ncmds, _, _, _ = struct.unpack_from("<IiiIIIII", d, 0)
    if magic != 0xFEEDFACF:
        raise BadBinary("not a 64-bit little-endian Mach-O file")
    p, exports, undefined, dylibs, signed = 32, set(), set(), [], False
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", d, p)
        if cmd == 0x2:  # LC_SYMTAB
            symoff, nsyms, stroff, _ = struct.unpack_from("<IIII", d, p + 8)
            for k in range(nsyms):
                strx, ntype, nsect, ndesc, value = struct.unpack_from("<IBBHQ", d, symoff + 16 * k)
                name = cstr(d, stroff + strx)
                if ntype & 0xE0:
                    continue  # debugging entry
                if ntype & 0x01 and ntype & 0x0E == 0x0E:
                    exports.add(name[1:] if name.startswith("_") else name)
                elif ntype & 0x0E == 0:
                    undefined.add(name)
        elif cmd in (0xC, 0x80000018):  # LC_LOAD_DYLIB, LC_LOAD_WEAK_DYLIB
            dylibs.append(cstr(d, p + struct.unpack_from("<I", d, p + 8)[0]))
        elif cmd == 0x1D:  # LC_CODE_SIGNATURE
            signed = True
        p += size
    return dict(format="macho", machine=cputype, shared=filetype in (6, 8), exports=exports, imports=dylibs,
                versions=set(), signed=signed, undefined=undefined)


def info(path):
    d = Path(path).read_bytes()
    if d[:4] == b"\x7fELF":
        return elf_info(d)
    if d[:2] == b"MZ":
        return pe_info(d)
    if d[:4] == b"\xcf\xfa\xed\xfe":
        return macho_info(d)
    raise BadBinary(f"{path}: unknown binary format {d[:4]!r}")


def check_module(path, platform, glibc_max=GLIBC_MAX):
    fmt, machine = EXPECT[platform]
    i = info(path)
    if i["format"] != fmt:
        raise BadBinary(f"{path} ({platform}): format {i['format']}, not {fmt}")
    problems = []
    if i["machine"] != machine:
        problems.append(f"machine {i['machine']:#x}, not {machine:#x}")
    if not i["shared"]:
        problems.append("not a shared library")
    if "PyInit__core" not in i["exports"]:
        problems.append("PyInit__core not exported")
    allowed = {"elf": ELF_LIBS, "pe": PE_LIBS, "macho": MACHO_LIBS}[fmt]
    bad = [lib for lib in i["imports"] if not allowed.match(lib)]
    if bad:
        problems.append(f"imports {bad} (only Python's stable ABI and system libraries may be)")
    if fmt == "pe" and "python3.dll" not in [x.lower() for x in i["imports"]]:
        problems.append("does not import python3.dll")
    for v in i["versions"]:
        m = re.match(r"GLIBC_(\d+)\.(\d+)", v)
        if m and (int(m[1]), int(m[2])) > glibc_max:
            problems.append(f"needs {v} (newer than glibc {glibc_max[0]}.{glibc_max[1]})")
    if fmt == "macho":
        if platform == "macos-arm64" and not i["signed"]:
            problems.append("no code signature (arm64 macOS loads only signed code)")
        if not any(s.startswith("_Py") for s in i["undefined"]):
            problems.append("Python's symbols are not left to the loader")
    if problems:
        raise BadBinary(f"{path} ({platform}): " + "; ".join(problems))
    return i


def check_wheel(wheel, platform=None):
    wheel = Path(wheel)
    tag = wheel.stem.split("-")[-1]
    if wheel.stem.split("-")[-3:-1] != ["cp311", "abi3"]:
        raise BadBinary(f"{wheel.name}: not a cp311-abi3 wheel")
    platform = platform or TAGS.get(tag)
    if TAGS.get(tag) != platform:
        raise BadBinary(f"{wheel.name}: platform tag {tag} is not {platform}'s")
    module = "_core.pyd" if platform.startswith("windows") else "_core.abi3.so"
    with zipfile.ZipFile(wheel) as z, tempfile.TemporaryDirectory() as tmp:
        names = z.namelist()
        if f"rayvolume_core/{module}" not in names:
            raise BadBinary(f"{wheel.name}: no rayvolume_core/{module}")
        z.extract(f"rayvolume_core/{module}", tmp)
        return check_module(Path(tmp) / "rayvolume_core" / module, platform)


def main(argv):
    for w in argv:
        i = check_wheel(w)
        print(f"ok  {Path(w).name}: {i['format']} machine {i['machine']:#x}, exports PyInit__core, imports {i['imports']}")


if __name__ == "__main__":
    main(sys.argv[1:])
