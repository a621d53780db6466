"""Where the package and its checkout lie: every other module asks here instead of counting parents."""

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent  # cmr_deploy/
REPO = PACKAGE.parent  # the source checkout in an editable install (robots/, tests/, checkpoints/ beside it)
SHARED = REPO.parent / "shared"  # the workplace's read-only data (teachers, reference model), when present
