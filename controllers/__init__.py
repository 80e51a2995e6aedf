"""Controller roles and their implementations. The SDK is this package's public face:

from frobot.controllers import Controller, Param, register
"""

from frobot.controllers.sdk import (
    Controller,
    Param,
    Port,
    Role,
    available,
    implementation,
    nominal_plant,
    register,
)

__all__ = ["Controller", "Param", "Port", "Role", "available", "implementation", "nominal_plant", "register"]
