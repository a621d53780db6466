"""Unitree's request/response RPC over DDS, as the vendor's SDK speaks it (unitree_sdk2py.rpc): a service
NAME takes `unitree_api` Request_ samples on rt/api/NAME/request and answers with Response_ on
rt/api/NAME/response; a response carries the request's identity (id, api_id), a status code (0: done)
and a JSON string. Low rate (a few calls per run), so cyclonedds' own serializer, not `wire`'s bytes.

`Client` is what cmr-deploy calls the robot's services with; `Server` is what cmr-robot-sim answers with,
polled from its loop. Codes are the vendor's (rpc/internal.py)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable

API_TIMEOUT = 3104  # the vendor's RPC_ERR_CLIENT_API_TIMEOUT: no response in time
API_NOT_IMPLEMENTED = 3203  # RPC_ERR_SERVER_API_NOT_IMPL
QUEUE = 10  # the vendor's reader depth for both topics


def _topics(service: str) -> tuple[str, str]:
    return f"rt/api/{service}/request", f"rt/api/{service}/response"


def _endpoints(bus, topic_w: str, type_w, topic_r: str, type_r):
    from cyclonedds.pub import DataWriter
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    p = bus.participant
    writer = DataWriter(p, Topic(p, topic_w, type_w))
    reader = DataReader(p, Topic(p, topic_r, type_r), qos=Qos(Policy.History.KeepLast(QUEUE)))
    return writer, reader


class Client:
    """Calls one service: `call(api_id, parameter)` -> (status code, JSON data or None)."""

    def __init__(self, bus, service: str):
        from cmr_deploy.real.dds.idl import Request_, Response_

        self.service = service
        req, resp = _topics(service)
        self._w, self._r = _endpoints(bus, req, Request_, resp, Response_)

    def matched(self) -> bool:
        """Whether a server's request reader has matched (a request written before it would be lost)."""
        from cmr_deploy.real.dds.endpoints import matched_count

        return matched_count(self._w, "get_matched_subscriptions") > 0

    def call(self, api_id: int, parameter: dict | None = None, timeout: float = 1.0) -> tuple[int, str | None]:
        """Send one request; (code, data) of its response, or (API_TIMEOUT, None) when none came in `timeout` s
        (a server not yet discovered counts against the same timeout)."""
        from cmr_deploy.real.dds.idl import (
            Request_,
            RequestHeader_,
            RequestIdentity_,
            RequestLease_,
            RequestPolicy_,
        )

        t_end = time.monotonic() + timeout
        while not self.matched() and time.monotonic() < t_end:
            time.sleep(0.01)
        if not self.matched():
            return API_TIMEOUT, None
        rid = time.monotonic_ns()  # the vendor's request id: its monotonic clock in ns
        header = RequestHeader_(RequestIdentity_(rid, api_id), RequestLease_(0), RequestPolicy_(0, False))
        self._w.write(Request_(header, json.dumps(parameter or {}), []))
        while time.monotonic() < t_end:
            for r in self._r.take(N=QUEUE):
                ident = getattr(getattr(r, "header", None), "identity", None)
                if ident is not None and ident.id == rid and ident.api_id == api_id:
                    return int(r.header.status.code), r.data
            time.sleep(0.005)
        return API_TIMEOUT, None


class Server:
    """Answers one service's requests with `handler(api_id, parameter JSON) -> (code, data JSON)`; `poll()`
    answers what has arrived (the caller's loop calls it). Requests asking for no reply get none."""

    def __init__(self, bus, service: str, handler: Callable[[int, str], tuple[int, str]]):
        from cmr_deploy.real.dds.idl import Request_, Response_

        self.handler, self.calls = handler, 0
        req, resp = _topics(service)
        self._w, self._r = _endpoints(bus, resp, Response_, req, Request_)

    def poll(self) -> int:
        """Answer every request received since the last poll; how many."""
        from cmr_deploy.real.dds.idl import Response_, ResponseHeader_, ResponseStatus_

        n = 0
        for r in self._r.take(N=QUEUE):
            ident = getattr(getattr(r, "header", None), "identity", None)
            if ident is None:  # not a sample (a disposed instance's info)
                continue
            code, data = self.handler(int(ident.api_id), r.parameter)
            if not r.header.policy.noreply:
                self._w.write(Response_(ResponseHeader_(ident, ResponseStatus_(code)), data, []))
            n += 1
        self.calls += n
        return n
