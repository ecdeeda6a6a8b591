// The config form, generated from the API's OpenAPI schema (components.schemas.Config and its $refs):
// one collapsible group per section, one input per parameter with its range, unit and help text, checked in
// the browser against the schema's bounds and again by the server, whose messages show beside the field.

function deref(schema, openapi) {
  if (schema && schema.$ref) {
    const name = schema.$ref.split("/").pop();
    const { $ref, ...rest } = schema;
    return { ...openapi.components.schemas[name], ...rest };
  }
  return schema;
}

function rangeText(s) {
  const low = s.minimum ?? s.exclusiveMinimum;
  const high = s.maximum ?? s.exclusiveMaximum;
  if (low === undefined && high === undefined) return "";
  const open = s.exclusiveMinimum !== undefined ? "(" : "[";
  const close = s.exclusiveMaximum !== undefined ? ")" : "]";
  return `${open}${low ?? "-∞"}, ${high ?? "∞"}${close}${s.unit ? " " + s.unit : ""}`;
}

// The value an input holds, or {error} saying why it is not acceptable (checked against the schema).
function readInput(input, s) {
  if (s.type === "boolean") return { value: input.checked };
  if (s.enum) return { value: input.value };
  if (s.type === "array") return { value: input.value.split(",").map((v) => v.trim()).filter(Boolean) };
  if (s.type === "string") return { value: input.value };
  const text = input.value.trim();
  const value = Number(text);
  if (text === "" || !Number.isFinite(value)) return { error: "enter a number" };
  if (s.type === "integer" && !Number.isInteger(value)) return { error: "enter a whole number" };
  const bad = (s.minimum !== undefined && value < s.minimum) || (s.maximum !== undefined && value > s.maximum) ||
    (s.exclusiveMinimum !== undefined && value <= s.exclusiveMinimum) ||
    (s.exclusiveMaximum !== undefined && value >= s.exclusiveMaximum);
  if (bad) return { error: `out of range: allowed ${rangeText(s)}` };
  return { value };
}

function writeInput(input, s, value) {
  if (s.type === "boolean") input.checked = Boolean(value);
  else if (s.type === "array") input.value = (value || []).join(", ");
  else input.value = value ?? "";
}

function makeInput(path, s) {
  let input;
  if (s.enum) {
    input = document.createElement("select");
    for (const choice of s.enum) {
      const option = document.createElement("option");
      option.value = option.textContent = choice;
      input.append(option);
    }
  } else {
    input = document.createElement("input");
    if (s.type === "boolean") input.type = "checkbox";
    else if (s.type === "number" || s.type === "integer") {
      input.type = "number";
      input.step = s.step ?? (s.type === "integer" ? 1 : "any");
      if (s.minimum !== undefined) input.min = s.minimum;
      if (s.maximum !== undefined) input.max = s.maximum;
    } else input.type = "text";
  }
  input.id = `cfg-${path}`;
  input.name = path;
  input.dataset.path = path;
  return input;
}

export class ConfigForm {
  constructor(form, openapi, onChange) {
    this.form = form;
    this.openapi = openapi;
    this.onChange = onChange;
    this.fields = new Map();             // path -> {input, schema, msg}
    const root = openapi.components.schemas.Config;
    form.replaceChildren();
    for (const [name, prop] of Object.entries(root.properties)) {
      const s = deref(prop, openapi);
      if (s.type === "object" || s.properties) {
        const group = document.createElement("details");
        group.className = "section";
        const summary = document.createElement("summary");
        summary.textContent = name;
        summary.title = s.description || "";
        group.append(summary, this.#build(s, name));
        if (name === "planner") group.open = true;
        form.append(group);
      } else {
        form.append(this.#leaf(name, s));
      }
    }
  }

  #build(schema, prefix) {
    const box = document.createElement("div");
    for (const [name, prop] of Object.entries(schema.properties || {})) {
      const s = deref(prop, this.openapi);
      const path = `${prefix}.${name}`;
      if (s.properties) {
        const set = document.createElement("fieldset");
        const legend = document.createElement("legend");
        legend.textContent = name;
        legend.title = s.description || "";
        set.append(legend, this.#build(s, path));
        box.append(set);
      } else {
        box.append(this.#leaf(path, s));
      }
    }
    return box;
  }

  #leaf(path, s) {
    const row = document.createElement("div");
    row.className = "field";
    row.dataset.path = path;
    const input = makeInput(path, s);
    const label = document.createElement("label");
    label.htmlFor = input.id;
    label.textContent = path.split(".").pop();
    const range = rangeText(s) || (s.unit ? s.unit : "");
    if (range) {
      const unit = document.createElement("span");
      unit.className = "range";
      unit.textContent = ` ${range}`;
      label.append(unit);
    }
    const help = document.createElement("small");
    help.className = "help";
    help.textContent = s.description || "";
    const msg = document.createElement("small");
    msg.className = "msg";
    msg.setAttribute("role", "alert");
    msg.id = `msg-${path}`;
    input.setAttribute("aria-describedby", msg.id);
    row.append(label, input, help, msg);
    input.addEventListener("change", () => this.#changed(path));
    this.fields.set(path, { input, schema: s, msg, row });
    return row;
  }

  #changed(path) {
    const field = this.fields.get(path);
    const read = readInput(field.input, field.schema);
    this.setMessage(path, read.error || "");
    if (read.error) return;
    const patch = {};
    let node = patch;
    const parts = path.split(".");
    parts.slice(0, -1).forEach((part) => { node = node[part] = {}; });
    node[parts[parts.length - 1]] = read.value;
    this.onChange(path, patch);
  }

  setMessage(path, text) {
    const field = this.fields.get(path);
    if (!field) return false;
    field.msg.textContent = text;
    field.row.classList.toggle("invalid", Boolean(text));
    field.input.setAttribute("aria-invalid", text ? "true" : "false");
    return true;
  }

  // Server errors [{field, message}] beside their fields; returns the ones no field could show.
  showErrors(errors) {
    return errors.filter((e) => !this.setMessage(e.field, e.message));
  }

  // Show the server's config; inputs being edited or holding a rejected value keep what the user typed.
  update(config) {
    for (const [path, field] of this.fields) {
      if (document.activeElement === field.input || field.row.classList.contains("invalid")) continue;
      let value = config;
      for (const part of path.split(".")) value = value?.[part];
      writeInput(field.input, field.schema, value);
    }
  }
}
