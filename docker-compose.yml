# A deployment that outgrows one machine's SQLite: PostgreSQL, one migration job, several stateless app
# replicas behind a proxy. Set MESHSTUDY_RESEARCHER_TOKEN in a .env file to a random secret (the server refuses a
# public bind with an empty or default one): python -c 'import secrets; print(secrets.token_urlsafe(32))'.
#
#   docker compose up -d db && docker compose run --rm migrate && docker compose up -d
#
# The migrate job upgrades the schema and loads the study configs once (generating the stimuli into the shared
# `data` volume); the replicas only serve.
# GLBs are immutable files (strong ETag, one-year cache), so a CDN or the proxy may cache them.
services:
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: meshstudy
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-meshstudy}
      POSTGRES_DB: meshstudy
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U meshstudy"]
      interval: 2s
      retries: 30

  migrate:
    build: .
    command: ["sh", "-c", "meshstudy db upgrade && meshstudy db load --no-progress study_configs/demo.yaml"]
    environment: &env
      MESHSTUDY_DATABASE_URL: postgresql+psycopg://meshstudy:${POSTGRES_PASSWORD:-meshstudy}@db:5432/meshstudy
      MESHSTUDY_RESEARCHER_TOKEN: ${MESHSTUDY_RESEARCHER_TOKEN:?set MESHSTUDY_RESEARCHER_TOKEN to a random secret}
      MESHSTUDY_DATA_DIR: /data
    volumes: [data:/data]
    depends_on:
      db: {condition: service_healthy}

  app:
    build: .
    command: ["meshstudy", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment: *env
    volumes: [data:/data]
    deploy:
      replicas: 3
    depends_on:
      migrate: {condition: service_completed_successfully}

  proxy:
    image: caddy:2
    command: ["caddy", "reverse-proxy", "--from", ":80", "--to", "app:8000"]
    ports: ["8080:80"]
    depends_on: [app]

volumes:
  pgdata:
  data:
