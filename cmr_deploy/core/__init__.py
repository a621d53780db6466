"""The ground every wing stands on: the policy contract (joints, defaults, gains, terms, history,
height-map grid, outputs, recurrent state, locked joints), checks of user input, one-line errors, atomic
file writes, file sniffing, portable paths, progress bars, contract fields from other frameworks'
metadata. numpy only."""

from cmr_deploy.core.lazy import lazy_api

__all__ = [
    "CmrError",
    "PolicyContract",
    "load_toml",
    "read_toml",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_json",
    "AtomicOutput",
]
__getattr__ = lazy_api(
    __name__,
    {
        "CmrError": "errors",
        "PolicyContract": "contract",
        "load_toml": "contract",
        "read_toml": "contract",
        "atomic_write_bytes": "fileio",
        "atomic_write_text": "fileio",
        "atomic_write_json": "fileio",
        "AtomicOutput": "fileio",
    },
)
