"""The workbench's REST face: the FastAPI app over the Session (api, routes_data), its errors, access guard,
uploads and /scene/ proxy, and the server that runs it beside the viser scene (server.start_server)."""
