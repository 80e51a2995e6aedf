"""Controller roles and their implementations. The SDK is this package's public face:

    from frobot.controllers import Controller, register
"""
from frobot.controllers.sdk import Controller, Port, Role, available, implementation, register  # noqa: F401
