"""rfvol's HTTP service: a thin FastAPI layer over the :mod:`rfvol` library (no numerics here).

Run it with ``rfvol-service`` (settings from ``RFVOL_*`` variables) or
``uvicorn --factory service.app:create_app``.
"""
