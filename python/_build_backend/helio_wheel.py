"""A PEP 517 build backend for helio_client that needs only the standard library.

Why: pip builds a pyproject package in an isolated environment and installs the backend's
requirements there from PyPI. These machines cannot reach PyPI, so a setuptools backend makes
plain ``pip install ./python`` fail. This backend has no requirements: it zips the package's
sources into a pure-Python wheel (the wheel format is PEP 427, the metadata PEP 566, editable
installs PEP 660 through a ``.pth`` file). It reads name, version and dependencies from
pyproject.toml (PEP 621) with ``tomllib`` (Python 3.11).
"""

import base64
import hashlib
import io
import os
import tarfile
import tomllib
import zipfile

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _project():
    with open(os.path.join(_ROOT, "pyproject.toml"), "rb") as f:
        data = tomllib.load(f)
    return data["project"], data.get("tool", {}).get("helio_wheel", {})


def _dist_name(project):
    return project["name"].replace("-", "_")


def _metadata(project):
    lines = [
        "Metadata-Version: 2.1",
        f"Name: {project['name']}",
        f"Version: {project['version']}",
        f"Summary: {project.get('description', '')}",
    ]
    if "requires-python" in project:
        lines.append(f"Requires-Python: {project['requires-python']}")
    for dep in project.get("dependencies", []):
        lines.append(f"Requires-Dist: {dep}")
    for extra, deps in project.get("optional-dependencies", {}).items():
        lines.append(f"Provides-Extra: {extra}")
        lines += [f'Requires-Dist: {d}; extra == "{extra}"' for d in deps]
    return "\n".join(lines) + "\n"


def _dist_info_files(project):
    """The .dist-info members but RECORD, as {name: bytes}."""
    info = f"{_dist_name(project)}-{project['version']}.dist-info"
    files = {
        f"{info}/METADATA": _metadata(project).encode(),
        f"{info}/WHEEL": (
            "Wheel-Version: 1.0\nGenerator: helio_wheel\nRoot-Is-Purelib: true\n"
            "Tag: py3-none-any\n"
        ).encode(),
    }
    scripts = project.get("scripts", {})
    if scripts:
        body = "[console_scripts]\n" + "".join(f"{k} = {v}\n" for k, v in scripts.items())
        files[f"{info}/entry_points.txt"] = body.encode()
    return info, files


def _package_files(tool):
    files = {}
    for package in tool.get("packages", []):
        base = os.path.join(_ROOT, package)
        for dirpath, dirnames, filenames in os.walk(base):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            for name in sorted(filenames):
                if name.endswith(".py") or name == "py.typed":
                    path = os.path.join(dirpath, name)
                    with open(path, "rb") as f:
                        files[os.path.relpath(path, _ROOT).replace(os.sep, "/")] = f.read()
    return files


def _write_wheel(wheel_directory, members, project, info):
    name = f"{_dist_name(project)}-{project['version']}-py3-none-any.whl"
    record = []
    tmp = os.path.join(wheel_directory, name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for arcname, data in members.items():
            z.writestr(arcname, data)
            digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=")
            record.append(f"{arcname},sha256={digest.decode()},{len(data)}")
        record.append(f"{info}/RECORD,,")
        z.writestr(f"{info}/RECORD", "\n".join(record) + "\n")
    os.replace(tmp, os.path.join(wheel_directory, name))  # no partial wheel on failure
    return name


def get_requires_for_build_wheel(config_settings=None):
    return []


def get_requires_for_build_sdist(config_settings=None):
    return []


def get_requires_for_build_editable(config_settings=None):
    return []


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    project, tool = _project()
    info, members = _dist_info_files(project)
    return _write_wheel(wheel_directory, {**_package_files(tool), **members}, project, info)


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    """An editable install: a .pth file that puts the source folder on sys.path."""
    project, _ = _project()
    info, members = _dist_info_files(project)
    members[f"{_dist_name(project)}.pth"] = (_ROOT + "\n").encode()
    return _write_wheel(wheel_directory, members, project, info)


def build_sdist(sdist_directory, config_settings=None):
    project, tool = _project()
    base = f"{_dist_name(project)}-{project['version']}"
    name = base + ".tar.gz"
    files = {**_package_files(tool)}
    for extra in ("pyproject.toml", "_build_backend/helio_wheel.py"):
        with open(os.path.join(_ROOT, extra), "rb") as f:
            files[extra] = f.read()
    files["PKG-INFO"] = _metadata(project).encode()
    tmp = os.path.join(sdist_directory, name + ".part")
    with tarfile.open(tmp, "w:gz") as t:
        for arcname, data in files.items():
            ti = tarfile.TarInfo(f"{base}/{arcname}")
            ti.size = len(data)
            t.addfile(ti, io.BytesIO(data))
    os.replace(tmp, os.path.join(sdist_directory, name))
    return name
