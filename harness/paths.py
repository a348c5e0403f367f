"""Where the harness keeps its files: demonstrations, the MLflow store, Tune's storage."""

from __future__ import annotations

import os
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1]
"""The project's checkout (an editable install): its committed experts, sweeps and results."""
ROOT = Path(os.environ.get("HARNESS_HOME", CHECKOUT))
"""Where the harness reads and writes (experts, demonstrations, MLflow, Tune, results, logs):
the checkout, or HARNESS_HOME."""


def folder_problem(folder: Path) -> str | None:
    """Why ``folder`` cannot be a folder to write into, or None: it is a file, or the nearest of
    its parents that exists is a file or not writable."""
    if folder.exists() and not folder.is_dir():
        return "is a file, not a folder"
    parent = folder
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        return f"cannot be created: {parent} is a file, not a folder"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot be created: {parent} is not writable"
    return None


def check_home() -> None:
    """A UsageError where HARNESS_HOME names a file, or a folder that cannot be created."""
    from harness.errors import UsageError

    if "HARNESS_HOME" in os.environ and (problem := folder_problem(ROOT)):
        raise UsageError(f"HARNESS_HOME {ROOT} {problem}")


def data_dir() -> Path:
    """Demonstrations: HARNESS_DATA or <root>/data/demonstrations."""
    return Path(os.environ.get("HARNESS_DATA", ROOT / "data" / "demonstrations"))


def mlruns_dir() -> Path:
    return ROOT / "mlruns"


def has_store() -> bool:
    """Whether there is an MLflow store to read: MLFLOW_TRACKING_URI names one, or the embedded
    sqlite store exists (``tracking_uri`` would create it)."""
    return "MLFLOW_TRACKING_URI" in os.environ or (mlruns_dir() / "mlflow.db").exists()


TRACKING_SCHEMES = ("file", "sqlite", "http", "https", "postgresql", "mysql", "mssql", "databricks")
"""The MLflow tracking-store URI schemes (``mysql+pymysql`` and the like count as ``mysql``)."""


def tracking_uri() -> str:
    """MLFLOW_TRACKING_URI, or the embedded sqlite store under mlruns/. A UsageError where the
    variable names no store MLflow knows (its scheme is not one of ``TRACKING_SCHEMES``)."""
    uri = os.environ.get("MLFLOW_TRACKING_URI")
    if uri:
        from urllib.parse import urlsplit

        from harness.errors import UsageError

        scheme = urlsplit(uri).scheme.split("+")[0]
        if scheme and scheme not in TRACKING_SCHEMES:
            raise UsageError(
                f"MLFLOW_TRACKING_URI {redacted(uri)} has the scheme {scheme!r}, which is no MLflow store "
                f"(one of: {', '.join(TRACKING_SCHEMES)})"
            )
        return uri
    mlruns_dir().mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{mlruns_dir() / 'mlflow.db'}"


def redacted(uri: str) -> str:
    """A URI fit to print: any user name and password replaced by ``***``."""
    from urllib.parse import urlsplit, urlunsplit

    parts = urlsplit(uri)
    if parts.username is None and parts.password is None:
        return uri
    host = parts.hostname or ""
    netloc = f"***@{host}" + (f":{parts.port}" if parts.port else "")
    return urlunsplit(parts._replace(netloc=netloc))


def connect_error(host: str, port: int, timeout: float = 5.0) -> str | None:
    """Why a TCP connection to ``host:port`` fails within ``timeout`` seconds, or None."""
    import socket

    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as e:
        return str(e.strerror or e)
    return None


DEFAULT_PORTS = {"http": 80, "https": 443, "postgresql": 5432, "mysql": 3306, "mssql": 1433}


def check_tracking_store(reading: bool = False) -> None:
    """A UsageError, before anything is written, where MLFLOW_TRACKING_URI names a store this
    MLflow cannot use: a file store (MLflow 3 refuses them unless MLFLOW_ALLOW_FILE_STORE is set),
    a database whose driver is not installed, a server or database that accepts no connection
    (MLflow would retry for minutes) or, when ``reading``, a sqlite or file store that does not
    exist (MLflow would create an empty one)."""
    from urllib.parse import unquote, urlsplit

    from harness.errors import UsageError

    uri = os.environ.get("MLFLOW_TRACKING_URI")
    if not uri:
        return
    tracking_uri()  # the scheme
    shown = redacted(uri)
    parts = urlsplit(uri)
    scheme = parts.scheme.split("+")[0]
    if scheme in ("file", "") and os.environ.get("MLFLOW_ALLOW_FILE_STORE", "").lower() not in ("true", "1"):
        raise UsageError(
            f"MLFLOW_TRACKING_URI {shown} is a file store, which MLflow 3 no longer opens "
            "(use sqlite:///PATH/mlflow.db or a tracking server)"
        )
    if scheme in ("postgresql", "mysql", "mssql"):
        from sqlalchemy.engine import make_url

        try:
            make_url(uri).get_dialect().import_dbapi()
        except ImportError as e:
            raise UsageError(
                f"MLFLOW_TRACKING_URI {shown} needs the database driver {e.name!r}, which is not installed"
            ) from None
    if scheme in DEFAULT_PORTS and parts.hostname:
        why = connect_error(parts.hostname, parts.port or DEFAULT_PORTS[scheme])
        if why is not None:
            raise UsageError(f"cannot reach the MLflow tracking store at {shown}: {why}")
    if not reading:
        return
    local = None
    if scheme == "sqlite" and uri.startswith("sqlite:///"):
        local = Path(unquote(uri[len("sqlite:///") :]))
    elif scheme in ("file", ""):
        local = Path(unquote(parts.path))
    if local is not None and not local.exists():
        raise UsageError(f"no MLflow store at {local} (MLFLOW_TRACKING_URI {shown}): nothing to read")


def artifact_root() -> str:
    return (mlruns_dir() / "artifacts").as_uri()


def tune_storage() -> Path:
    """Tune's storage (absolute): HARNESS_TUNE_STORAGE or <root>/mlruns/tune."""
    return Path(os.environ.get("HARNESS_TUNE_STORAGE", mlruns_dir() / "tune")).resolve()


def fmdp_cache_dir() -> Path:
    """Trained f-MDPs (harness.cache): HARNESS_FMDP_CACHE or the artifact store's fmdp-cache/.

    On a cluster, point it at a file system every node shares.
    """
    return Path(os.environ.get("HARNESS_FMDP_CACHE", mlruns_dir() / "artifacts" / "fmdp-cache")).resolve()
