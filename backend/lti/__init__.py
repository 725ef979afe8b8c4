"""vdlab as an LTI 1.3 tool (IMS LTI 1.3 core + Advantage: Deep Linking, NRPS, AGS).

The protocol is pylti1p3's (state and nonce, id_token signature against the platform's JWKS,
registration, deployment, message validators, deep-linking response JWT, service tokens, NRPS and
AGS calls). This package is the small adapter it needs and what a launch means to vdlab:

- ``adapter.py``  pylti1p3's Request / cookie / session / tool-config interfaces over FastAPI and the
                  database (platforms registered by an admin; launch state in a table, so any web
                  process can finish a login another started);
- ``keys.py``     the tool's RSA key (generated once, kept in the database) and its JWKS;
- ``platforms.py`` registration of a platform (CLI and admin API);
- ``launch.py``   login initiation, launch validation, LMS user/context -> vdlab account/course;
- ``services.py`` deep-linking response, NRPS roster sync, AGS line item + score passback with retries;
- ``identity.py`` LMS people, courses and roles -> vdlab accounts, courses and course roles;
- ``keysets.py``  the platforms' JWKS, cached per process, fetched outside the admission gate;
- ``refusal.py``  a refused login or launch as a page for the person in the LMS frame (and the log);
- ``platform_storage.py`` launches without third-party cookies (LTI platform storage, session code).

HTTP to the platform (JWKS, token, NRPS, AGS) goes through one ``requests.Session`` per app
(``app.state.lti_http``) with a timeout; the tests mount the test platform on it.
"""
