# sed_server: the daemon's network side: connections, the server, the --http endpoint (metrics,
# live page, Server-Sent Events), observers, PROXY protocol, TLS, readiness. LibTorch only behind
# LoadServedModel (sed_torchscript, private).
sed_library(sed_server connection.cc server.cc http_endpoint.cc metrics_text.cc observer_hub.cc
            live_page.cc readiness.cc proxy_protocol.cc tls_context.cc)
# connection.h and tls_context.h name Asio's SSL stream: OpenSSL's headers are part of the API.
target_link_libraries(sed_server PUBLIC sed_session sed_wire Boost::headers Threads::Threads
                                        OpenSSL::SSL OpenSSL::Crypto
                                 PRIVATE sed_torchscript PkgConfig::SYSTEMD)
