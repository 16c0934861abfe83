"""Deployment files, checked without a Docker engine: compose keys, Dockerfile steps, settings documented in docs/service.md."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import yaml

from service.config import Settings

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = yaml.safe_load((ROOT / "docker" / "compose.yml").read_text())
DOCKERFILE = (ROOT / "docker" / "Dockerfile").read_text()
SETUP = (ROOT / ".ci" / "setup").read_text()
SETTING_VARS = {f"RFVOL_{name.upper()}" for name in Settings.model_fields}


def _joined(text: str) -> str:
    return text.replace("\\\n", " ")


def _apt_packages(text: str) -> set[str]:
    """Packages of the ``apt-get install -y`` steps (the Dockerfile) and ``apt_install`` calls (.ci/setup), arrays expanded."""
    arrays = {m.group(1): shlex.split(m.group(2)) for m in re.finditer(r"^([A-Z_]+)=\(([^)]*)\)$", text, flags=re.M)}
    code = re.sub(r"^\s*#.*$", "", _joined(text), flags=re.M)
    found = set()
    for match in re.finditer(r"(?:apt-get install -y|\bapt_install) ([^\n&;|]*)", code):
        for word in shlex.split(match.group(1)):
            if array := re.fullmatch(r"\$\{([A-Z_]+)\[@\]\}", word):
                found |= set(arrays[array.group(1)])
            elif not word.startswith("-") and "$" not in word:
                found.add(word)
    return found


def _pip_targets(text: str) -> list[str]:
    return [m.group(1) for m in re.finditer(r"pip install [^\n]*?-e '?(\.\[[a-z,]+\])'?", _joined(text))]


def test_compose_service_keys() -> None:
    assert set(COMPOSE) == {"name", "services", "volumes"}
    service = COMPOSE["services"]["rfvol"]
    assert service["build"] == {"context": "..", "dockerfile": "docker/Dockerfile"}
    assert (ROOT / "docker" / ".." / service["build"]["dockerfile"]).is_file()
    assert service["ports"] == ["8000:8000"]
    volume, mount = service["volumes"][0].split(":")
    assert volume in COMPOSE["volumes"] and mount == "/data"
    assert service["environment"]["RFVOL_DATABASE"].startswith(mount + "/")
    assert "/health" in " ".join(service["healthcheck"]["test"])
    assert service["restart"] == "unless-stopped"


def test_compose_documents_every_setting_and_they_parse(monkeypatch: pytest.MonkeyPatch) -> None:
    environment = COMPOSE["services"]["rfvol"]["environment"]
    assert set(environment) == SETTING_VARS
    for key, value in environment.items():
        # compose substitutes ${VAR:-default} with the default when VAR is unset
        monkeypatch.setenv(key, re.sub(r"\$\{[A-Z_]+:-([^}]*)\}", r"\1", str(value)))
    settings = Settings()
    assert settings.api_key is None and settings.cors_origins == []
    assert settings.host == "0.0.0.0" and settings.port == 8000 and settings.meshes_dir == Path("/app/meshes")
    # every ${VAR:-default} the file shows is the setting's own default
    for key, value in environment.items():
        if str(value).startswith("${"):
            name = key.removeprefix("RFVOL_").lower()
            assert getattr(settings, name) == Settings.model_fields[name].get_default(call_default_factory=True), key


def test_dockerfile_is_slim_non_root_with_healthcheck() -> None:
    stages = re.findall(r"^FROM (.+)$", DOCKERFILE, flags=re.M)
    assert stages[-1] == "python:3.11-slim"  # the image that runs; earlier stages only fetch
    users = re.findall(r"^USER (\S+)", DOCKERFILE, flags=re.M)
    assert users and users[-1] not in ("root", "0")
    assert re.search(r"^HEALTHCHECK .*\n?.*127\.0\.0\.1:8000/health", _joined(DOCKERFILE), flags=re.M)
    assert re.search(r'^CMD \["rfvol-service"\]', DOCKERFILE, flags=re.M)
    assert "RFVOL_DATABASE=/data/rfvol.sqlite3" in _joined(DOCKERFILE)
    for line in re.findall(r"^COPY (?!--from)(.+)$", DOCKERFILE, flags=re.M):
        for copied in line.split()[:-1]:
            assert (ROOT / copied).exists(), copied


def test_ci_setup_mirrors_the_dockerfile() -> None:
    # the image's only apt step: open3d's system libraries (test_system_libraries.py checks them against the wheel)
    assert "libusb-1.0-0" in _apt_packages(DOCKERFILE)
    # the set-up adds npm where it is missing (the image's viewer stage has it), the test browser and the
    # PostgreSQL server the store's tests start (the image talks to one; it runs none)
    tools = {"nodejs", "npm", "chromium", "chromium-driver", "postgresql"}
    assert _apt_packages(SETUP) == _apt_packages(DOCKERFILE) | tools
    (image,) = _pip_targets(DOCKERFILE)
    (ci,) = _pip_targets(SETUP)
    assert image == ".[service,dask,postgresql]" and ci == ".[test]"
    extras = re.search(
        r'^test = \[\n  "rfvol\[service,dask,postgresql\]",', (ROOT / "pyproject.toml").read_text(), flags=re.M
    )
    assert extras, "the test extra must include the service, dask and postgresql extras the image installs"


def test_service_doc_documents_every_setting() -> None:
    # the settings table of docs/service.md, one row per variable, and the README points to it
    doc = (ROOT / "docs" / "service.md").read_text()
    rows = re.findall(r"^\| `(RFVOL_[A-Z_]+)` \| ", doc, flags=re.M)
    assert sorted(rows) == sorted(SETTING_VARS), "one row per setting, none undocumented, none stale"
    assert "](docs/service.md)" in (ROOT / "README.md").read_text()


@pytest.mark.parametrize(("value", "ok"), [("0", True), ("1", True), ("4.5", True), ("0.5", False), ("-1", False)])
def test_field_band_is_off_or_at_least_one(monkeypatch: pytest.MonkeyPatch, value: str, ok: bool) -> None:
    from pydantic import ValidationError

    monkeypatch.setenv("RFVOL_FIELD_BAND", value)
    if ok:
        assert Settings().field_band == float(value)
        return
    with pytest.raises(ValidationError, match=r"field_band"):
        Settings()


def test_viewer_scripts_come_from_the_lock_file_in_both() -> None:
    lock = "service/viewer/package-lock.json"
    assert (ROOT / lock).is_file()
    assert re.search(
        r"^COPY service/viewer/package\.json service/viewer/package-lock\.json \./$", DOCKERFILE, flags=re.M
    )
    assert re.search(r"^RUN npm ci ", DOCKERFILE, flags=re.M)
    assert re.search(
        r"^COPY --from=viewer /viewer/node_modules \./service/viewer/node_modules$", DOCKERFILE, flags=re.M
    )
    assert "npm ci --prefix service/viewer" in SETUP
    # the copy lands where the service looks for three.js
    from service.routes.viewer import THREE_DIR

    assert THREE_DIR.relative_to(ROOT).as_posix() == "service/viewer/node_modules/three"


def test_numba_cache_is_written_by_the_user_that_runs_the_service() -> None:
    # numba caches a kernel beside its source only where that folder is writable, else under the
    # user's home: compiled as root beside the root-owned /app package, the cache is unusable to
    # rfvol and every container compiles again. So the cache is a folder of its own
    # (NUMBA_CACHE_DIR, set for the build and the service alike), created and handed to rfvol, who
    # then compiles the kernels into it.
    steps = [line for line in _joined(DOCKERFILE).splitlines() if re.match(r"(ENV|RUN|USER) ", line)]

    def step(pattern: str) -> int:
        found = [i for i, line in enumerate(steps) if re.search(pattern, line)]
        assert found, f"no Dockerfile step matches {pattern}"
        return found[0]

    (cache_dir,) = re.findall(r"^ENV NUMBA_CACHE_DIR=(\S+)$", DOCKERFILE, flags=re.M)
    assert not cache_dir.startswith(("/app/", "/data/")), (
        "outside the root-owned package and the volume that would hide it"
    )
    owned = step(r'^RUN mkdir -p [^&]*"\$NUMBA_CACHE_DIR".*&& chown rfvol:rfvol [^&]*"\$NUMBA_CACHE_DIR"')
    user = step(r"^USER rfvol$")
    compiled = step(r"^RUN python -c .*compile_kernels\(\)")
    assert step(r"^ENV NUMBA_CACHE_DIR=") < owned < user < compiled, (
        "set, created and owned, then USER rfvol, then compiled"
    )
    assert [line for line in steps[user:] if line.startswith("USER ")] == ["USER rfvol"], (
        "and the service runs as rfvol"
    )


SCALE = yaml.safe_load((ROOT / "docker" / "compose.scale.yml").read_text())
NGINX = (ROOT / "docker" / "nginx.conf").read_text()


def test_the_scaled_compose_file_wires_postgres_dask_and_two_replicas_behind_one_port(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    services = SCALE["services"]
    assert set(services) == {"db", "scheduler", "worker", "api", "proxy"}
    assert services["db"]["image"].startswith("postgres:") and services["proxy"]["image"].startswith("nginx:")
    for name in ("scheduler", "worker", "api"):  # one image, built from the Dockerfile the plain file uses
        assert services[name]["build"] == COMPOSE["services"]["rfvol"]["build"]
        assert services[name]["image"] == COMPOSE["services"]["rfvol"]["image"]
    assert services["api"]["deploy"]["replicas"] == 2 and services["worker"]["deploy"]["replicas"] == 2
    worker = services["worker"]["command"]
    assert worker[:3] == ["dask", "worker", "tcp://scheduler:8786"]
    assert worker[worker.index("--nthreads") + 1] == "1" and worker[worker.index("--nworkers") + 1] == "1"
    scheduler = services["scheduler"]["command"]
    assert scheduler[:2] == ["dask", "scheduler"] and scheduler[scheduler.index("--port") + 1] == "8786"
    assert "ports" not in services["api"]  # reached through the proxy only
    assert services["proxy"]["ports"] == ["8000:80"]

    environment = services["api"]["environment"]
    assert set(environment) <= SETTING_VARS
    for key, value in environment.items():
        monkeypatch.setenv(key, re.sub(r"\$\{[A-Z_]+:-([^}]*)\}", r"\1", str(value)))
    settings = Settings()
    assert settings.database == "postgresql://rfvol:rfvol@db:5432/rfvol"
    assert settings.dask_scheduler == "tcp://scheduler:8786"
    db = services["db"]["environment"]
    assert (db["POSTGRES_USER"], db["POSTGRES_DB"]) == ("rfvol", "rfvol")
    assert db["POSTGRES_PASSWORD"] == "${RFVOL_DB_PASSWORD:-rfvol}" and "${RFVOL_DB_PASSWORD:-rfvol}@db:5432" in str(
        environment["RFVOL_DATABASE"]
    )
    assert services["api"]["depends_on"] == {
        "db": {"condition": "service_healthy"},
        "scheduler": {"condition": "service_healthy"},
    }
    assert services["proxy"]["depends_on"] == {"api": {"condition": "service_healthy"}}

    # the proxy: its config is the file beside, it listens where compose publishes and sends to the api replicas
    (mount,) = services["proxy"]["volumes"]
    source, target, _ = mount.split(":")
    assert (ROOT / "docker" / source).resolve() == (ROOT / "docker" / "nginx.conf") and target.startswith("/etc/nginx/")
    assert re.search(r"^\s*listen 80;", NGINX, flags=re.M)
    assert re.search(r"upstream (\w+) \{[^}]*zone \w+ \d+k;[^}]*server api:8000 resolve;", NGINX)
    assert "resolver 127.0.0.11" in NGINX and "proxy_pass http://rfvol_api;" in NGINX  # replicas found again
    version = re.fullmatch(r"nginx:(\d+)\.(\d+)-alpine", services["proxy"]["image"])
    assert version and (int(version.group(1)), int(version.group(2))) >= (1, 28)  # upstream "resolve" (1.27.3)
    body = re.search(r"client_max_body_size (\d+)m;", NGINX)
    assert body and int(body.group(1)) * 2**20 > Settings.model_fields["max_upload_bytes"].default
    assert "non_idempotent" not in NGINX  # a POST a replica started is never sent to the other
