"""open3d's system libraries: the installed wheel's ELF entries against what the image and the set-up install.

``import open3d`` loads the wheel's extension module, which loads ``libOpen3D.so``; the dynamic loader
then needs every library their ``DT_NEEDED`` entries name. Each must be a file of the wheel (in its
package or a ``.libs`` folder beside it), a library of the base image, or one of a Debian package that
docker/Dockerfile and .ci/setup both install; else open3d does not import and rfvol falls back to the
slower numpy distance reference.
"""

from __future__ import annotations

import importlib.machinery
import importlib.metadata
import re
import shlex
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCKERFILE = (ROOT / "docker" / "Dockerfile").read_text()
SETUP = (ROOT / ".ci" / "setup").read_text()

# The libraries every python:3.11-slim image has: it is debian:bookworm-slim plus Python, and every
# Debian image carries glibc (libc6, essential), libgcc-s1 (a dependency of libc6) and libstdc++6
# (a dependency of apt, priority required). Nothing else counts as given: libudev1 and libidn2-0
# are also there today, but only because apt's own dependencies pull them in, so the image names them.
BASE_IMAGE = {
    "libc.so.6": "libc6",
    "libm.so.6": "libc6",
    "libpthread.so.0": "libc6",
    "libdl.so.2": "libc6",
    "librt.so.1": "libc6",
    "ld-linux-x86-64.so.2": "libc6",
    "ld-linux-aarch64.so.1": "libc6",
    "libgcc_s.so.1": "libgcc-s1",
    "libstdc++.so.6": "libstdc++6",
}

# Each system library an open3d wheel has been seen to need, with the Debian bookworm package that
# ships it (``dpkg -S``; test_packages_are_the_ones_dpkg_names checks where dpkg is present).
SYSTEM_PACKAGES = {
    "libGL.so.1": "libgl1",
    "libEGL.so.1": "libegl1",
    "libX11.so.6": "libx11-6",
    "libudev.so.1": "libudev1",
    "libusb-1.0.so.0": "libusb-1.0-0",
    "libidn2.so.0": "libidn2-0",
    "libgomp.so.1": "libgomp1",
}
# Installed although the wheel installed now may not need it: open3d 0.18's wheels link OpenMP
# (libgomp.so.1), later ones moved to TBB, which they bundle, and pyproject still accepts 0.18.
FOR_OLDER_WHEELS = {"libgomp1"}

SHT_DYNAMIC = 6
DT_NULL, DT_NEEDED = 0, 1


def elf_needed(path: Path) -> list[str]:
    """The ``DT_NEEDED`` entries of an ELF file: the sonames the dynamic loader must find before it runs.

    Reads the section headers, the dynamic section and its string table (the System V gABI's
    "Dynamic Section"); 32 or 64 bits, either byte order. No third-party ELF reader, no binutils.
    """
    with path.open("rb") as file:
        ident = file.read(16)
        if ident[:4] != b"\x7fELF":
            raise ValueError(f"path is not an ELF file: {path}")
        wide = ident[4] == 2
        order = "<" if ident[5] == 1 else ">"
        header = struct.Struct(order + ("HHIQQQIHHHHHH" if wide else "HHIIIIIHHHHHH"))
        fields = header.unpack(file.read(header.size))
        section_offset, section_size, section_count = fields[5], fields[10], fields[11]
        section = struct.Struct(order + ("IIQQQQIIQQ" if wide else "IIIIIIIIII"))
        file.seek(section_offset)
        # (name, type, flags, address, offset, size, link, info, alignment, entry size) per section
        sections = [section.unpack(file.read(section_size)[: section.size]) for _ in range(section_count)]
        entry = struct.Struct(order + ("qQ" if wide else "iI"))
        needed = []
        for _, kind, _, _, offset, size, link, *_ in sections:
            if kind != SHT_DYNAMIC:
                continue
            file.seek(offset)
            table = file.read(size)
            # the dynamic section's sh_link is its string table
            strings_offset, strings_size = sections[link][4], sections[link][5]
            file.seek(strings_offset)
            strings = file.read(strings_size)
            for tag, value in entry.iter_unpack(table):
                if tag == DT_NULL:
                    break
                if tag == DT_NEEDED:
                    needed.append(strings[value : strings.index(b"\0", value)].decode())
    return needed


def shell_array(name: str) -> list[str]:
    """The words of the bash array ``NAME=(...)`` in .ci/setup."""
    match = re.search(rf"^{name}=\(([^)]*)\)$", SETUP, flags=re.M)
    assert match, f".ci/setup defines no array {name}"
    return shlex.split(match.group(1))


def dockerfile_packages() -> set[str]:
    """The packages of the image's ``apt-get install -y`` step."""
    (words,) = re.findall(r"apt-get install -y ([^&\n]*)", DOCKERFILE.replace("\\\n", " "))
    return {word for word in shlex.split(words) if not word.startswith("-")}


@pytest.fixture(scope="module")
def open3d_files() -> list[Path]:
    """The files of the installed open3d wheel (``open3d-cpu`` on Linux x86-64, ``open3d`` elsewhere)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("ELF shared libraries and Debian packages: Linux only")
    owners = importlib.metadata.packages_distributions().get("open3d")
    if not owners:
        pytest.skip("open3d is not installed: pip install -e '.[test]'")
    return [Path(str(f.locate())) for f in importlib.metadata.distribution(owners[0]).files or []]


@pytest.fixture(scope="module")
def open3d_needed(open3d_files: list[Path]) -> dict[str, list[str]]:
    """Each soname → the wheel's files that need it, for each library the wheel does not ship.

    Starts from the wheel's Python extension modules (what ``import open3d`` loads) and follows the
    libraries the wheel ships itself (``libOpen3D.so``, ``libtbb.so``). The ops libraries for PyTorch
    and TensorFlow are left out: only ``open3d.ml.torch``/``open3d.ml.tf`` load them, next to a
    framework whose wheel ships the libraries they need, and rfvol imports neither.
    """
    shipped = {path.name: path for path in open3d_files}
    # the tagged suffixes (.cpython-311-x86_64-linux-gnu.so, .abi3.so): a bare .so may be any library
    extension = tuple(suffix for suffix in importlib.machinery.EXTENSION_SUFFIXES if suffix != ".so")
    todo = [path for path in open3d_files if path.name.endswith(extension)]
    assert todo, "no extension module in the open3d wheel"
    seen: set[Path] = set()
    outside: dict[str, list[str]] = {}
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for soname in elf_needed(path):
            if soname in shipped:
                todo.append(shipped[soname])
            else:
                outside.setdefault(soname, []).append(path.name)
    return outside


def test_elf_reader_agrees_with_readelf(open3d_files: list[Path]) -> None:
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.skip("no readelf (binutils) to compare with")
    libraries = [path for path in open3d_files if ".so" in path.name]
    assert libraries
    for path in libraries:
        dynamic = subprocess.run([readelf, "-d", str(path)], capture_output=True, text=True, check=True).stdout
        assert elf_needed(path) == re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dynamic), path.name


def test_every_library_open3d_needs_is_in_the_image_and_the_setup(open3d_needed: dict[str, list[str]]) -> None:
    assert "libc.so.6" in open3d_needed  # the walk reached the wheel's libraries
    image, setup = dockerfile_packages(), set(shell_array("SYSTEM_PACKAGES"))
    checked = set(shell_array("SYSTEM_LIBRARIES"))
    for soname, users in sorted(open3d_needed.items()):
        if soname in BASE_IMAGE:
            continue
        library = f"{soname} (needed by {', '.join(users)})"
        assert soname in SYSTEM_PACKAGES, f"{library}: add the Debian package that ships it to SYSTEM_PACKAGES here"
        package = SYSTEM_PACKAGES[soname]
        assert package in image, f"{library} comes from {package}, which docker/Dockerfile does not install"
        assert package in setup, f"{library} comes from {package}, which .ci/setup does not install"
        assert soname in checked, f".ci/setup does not look for {soname} before deciding to install"


def test_the_image_and_the_setup_install_the_same_packages_each_needed(open3d_needed: dict[str, list[str]]) -> None:
    image, setup = dockerfile_packages(), shell_array("SYSTEM_PACKAGES")
    assert image == set(setup) and len(setup) == len(set(setup))
    # .ci/setup looks for exactly the libraries of the packages it installs
    shipped_by_them = sorted(soname for soname, package in SYSTEM_PACKAGES.items() if package in image)
    assert sorted(shell_array("SYSTEM_LIBRARIES")) == shipped_by_them
    unneeded = image - {SYSTEM_PACKAGES[soname] for soname in open3d_needed if soname in SYSTEM_PACKAGES}
    assert unneeded <= FOR_OLDER_WHEELS, (
        f"installed, but no library open3d needs comes from them: {sorted(unneeded - FOR_OLDER_WHEELS)}"
    )


def _ldconfig_paths() -> dict[str, str]:
    """Each soname → its file, as the dynamic loader's cache lists them (first entry of each name)."""
    ldconfig = shutil.which("ldconfig") or shutil.which("ldconfig", path="/sbin:/usr/sbin")
    if ldconfig is None:
        return {}
    listing = subprocess.run([ldconfig, "-p"], capture_output=True, text=True, check=False).stdout
    paths: dict[str, str] = {}
    for match in re.finditer(r"^\s+(\S+) \([^)]*\) => (\S+)$", listing, flags=re.M):
        paths.setdefault(match.group(1), match.group(2))
    return paths


def test_packages_are_the_ones_dpkg_names() -> None:
    dpkg_query = shutil.which("dpkg-query")
    paths = _ldconfig_paths()
    packages = BASE_IMAGE | SYSTEM_PACKAGES
    found = {soname: paths[soname] for soname in packages if soname in paths}
    if dpkg_query is None or not found:
        pytest.skip("no dpkg, or none of the libraries installed, to ask which package ships them")
    for soname, path in sorted(found.items()):
        # merged /usr: dpkg may have recorded the file under /usr/lib while ldconfig lists /lib
        for candidate in (path, "/usr" + path):
            owner = subprocess.run([dpkg_query, "-S", candidate], capture_output=True, text=True, check=False)
            if owner.returncode == 0:
                break
        else:
            continue  # installed by hand, not by a package
        package = owner.stdout.split(":", 1)[0]
        assert package == packages[soname], f"dpkg says {soname} comes from {package}"
