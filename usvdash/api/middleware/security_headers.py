"""Security headers on every HTTP response: CSP, no framing by others, nosniff, no referrer.

The dashboard's own page loads only same-origin scripts, styles and sockets (no inline code),
so ``default-src 'self'`` holds for it. The proxied 3D scene under ``/viz/`` is viser's built
client, which needs inline styles, blob workers and WebAssembly, and is framed by our page:
it gets a looser policy that still allows no other origin and no framing but our own.
The chart's base map (``api.chart_tiles``) adds its one tile origin to the page's ``img-src``,
only when configured (``usvdash.tiles``).
"""

from __future__ import annotations

from starlette.types import ASGIApp, Message, Receive, Scope, Send

PAGE_CSP = ("default-src 'self'; img-src 'self' data: blob:; connect-src 'self'; object-src 'none'; "
            "base-uri 'none'; form-action 'self'; frame-src 'self'; frame-ancestors 'none'")


def page_csp(tile_origin: str | None = None) -> str:
    """The page's policy, with the chart's tile origin allowed for images when one is configured."""
    return PAGE_CSP if tile_origin is None else PAGE_CSP.replace(
        "img-src 'self' data: blob:", f"img-src 'self' data: blob: {tile_origin}", 1)
VIZ_CSP = ("default-src 'self'; script-src 'self' 'unsafe-inline' 'unsafe-eval' 'wasm-unsafe-eval' blob:; "
           "style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:; "
           "worker-src 'self' blob:; connect-src 'self' data: blob:; object-src 'none'; base-uri 'none'; "
           "frame-ancestors 'self'")
COMMON = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer"),
          (b"cross-origin-opener-policy", b"same-origin")]


class SecurityHeadersMiddleware:
    def __init__(self, app: ASGIApp, *, tile_origin: str | None = None) -> None:
        self.app = app
        self.page_csp = page_csp(tile_origin)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        viz = scope["path"].startswith("/viz/")
        extra = [(b"content-security-policy", (VIZ_CSP if viz else self.page_csp).encode()),
                 (b"x-frame-options", b"SAMEORIGIN" if viz else b"DENY"), *COMMON]

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                names = {k.lower() for k, _ in message.get("headers", [])}
                message = {**message, "headers": [*message.get("headers", []),
                                                  *(h for h in extra if h[0] not in names)]}
            await send(message)

        await self.app(scope, receive, send_with_headers)
