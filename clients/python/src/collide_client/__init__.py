"""collide-client: submit N-body collision records to a collide service, wait, and read the
post-collision bodies back; with :mod:`collide_client.rebound`, a REBOUND collision resolver
that answers each collision through the service, and :mod:`collide_client.replay` to answer
a fast run's collisions again with SPH."""

from .client import Batch, Client, CollideError, Evaluation, RecordError, RunSettings, UnknownKeyWarning
from .records import Body, Layer, Record
from .results import Debris, OutBody, Result

__all__ = [
    "Batch", "Body", "Client", "CollideError", "Debris", "Evaluation", "Layer", "OutBody", "Record",
    "RecordError", "Result", "RunSettings", "UnknownKeyWarning",
]
__version__ = "0.1.0"
