"""The wire contract of capture: typed message structs, key expressions, codec. Imports nothing of ours."""

from .codec import MessageError, decode, encode
from .keys import TOPICS, alive_key, alive_pattern, message_type, parse_key, run_keys, stats_key, topic_key
from .types import *  # noqa: F403
from .types import SCHEMA_VERSION, Message

__all__ = [
    "SCHEMA_VERSION",
    "TOPICS",
    "Message",
    "MessageError",
    "alive_key",
    "alive_pattern",
    "decode",
    "encode",
    "message_type",
    "parse_key",
    "run_keys",
    "stats_key",
    "topic_key",
]
