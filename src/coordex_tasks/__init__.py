"""Bundled tasks and demonstration recipes; importing this package registers them."""

from coordex_tasks import cartpole  # noqa: F401
from coordex_tasks import velocity  # noqa: F401
from coordex_tasks import tracking_body  # noqa: F401
from coordex_tasks import tracking_hand  # noqa: F401
from coordex_tasks import demos  # noqa: F401
from coordex_tasks import priors  # noqa: F401
from coordex_tasks import walkgrab  # noqa: F401
from coordex_tasks import walkpickturn  # noqa: F401
from coordex_tasks import openfridge  # noqa: F401
from coordex_tasks import pipelines  # noqa: F401
